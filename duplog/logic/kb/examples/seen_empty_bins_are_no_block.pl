% Step III with evidence from free space: the three bins of
% three_bins_are_a_block.pl, but depth rays passed through the window's five
% other bins.  A block there would have five bins seen empty:
% P_block * P_seen_empty^5 = 9.5e-16, less than the three bins as noise,
% P_fp^3 = 8e-6, so worth_seen/5 does not admit the window and the bins are
% noise (without the evidence they are a block, 3.04e-4).  probfilter would not
% send such a window; it is given here to show that the rules decide.
% (The data is what probfilter adds for this query; see the head of ../block_grouping.pl.)

:- consult('../domain.pl').
:- consult('../block_grouping.pl').

group(0,g).
column(0,0,0,1).
column(0,1,0,1).
column(1,0,0,1).
window(0,0,0,3,0).
rays(0,0,0,5,0,0,0).
covers(0,0,0,0,0).
covers(0,0,0,1,0).
covers(0,0,1,0,0).

%Expected outcome:
% grouping 8e-06
% noise(0,0,0,g)
% noise(0,1,0,g)
% noise(1,0,0,g)
