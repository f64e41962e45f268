% Step III with evidence from free space: six bins of a green block at (0,0)
% are seen, the two others hidden; a view the refinement left misplaced adds
% four more green bins in the columns (0,2) and (1,2), which the other views'
% depth rays pass through.  Without that evidence (S = 0 in both windows) the
% windows (0,0) and (0,1) hold six bins each, two of the others hidden, and tie
% at P_block * P_hidden^2 * P_fp^4 = 1.2e-7 (the block may land on the stray
% bins).  With it the window (0,1) holds four bins seen through:
% 0.95 * 0.9^2 * 0.001^4, less than its bins as noise, and the block is (0,0),
% the stray columns noise.  probfilter would not send the window (0,1) (not
% worth_seen/5); it is given here to show that the rules decide.
% (The data is what probfilter adds for this query; see the head of ../block_grouping.pl.)

:- consult('../domain.pl').
:- consult('../block_grouping.pl').

group(0,g).
column(0,0,0,2).
column(0,1,0,1).
column(0,2,0,2).
column(1,0,0,2).
column(1,1,0,1).
column(1,2,0,2).
window(0,0,0,6,0).
rays(0,0,0,0,2,0,0).
covers(0,0,0,0,0).
covers(0,0,0,1,0).
covers(0,0,1,0,0).
covers(0,0,1,1,0).
window(0,1,0,6,0).
rays(0,1,0,0,2,0,4).
covers(0,1,0,1,0).
covers(0,1,0,2,0).
covers(0,1,1,1,0).
covers(0,1,1,2,0).
overlap(0,0,0,1,0).

%Expected outcome:
% grouping 1.2312e-07
% block(0,0,0,g)
% noise(0,2,0,g)
% noise(1,2,0,g)
