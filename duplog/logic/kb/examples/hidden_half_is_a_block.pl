% Step III with evidence from free space: a red block whose back half no ray
% reached.  Its front half (columns (0,0) and (1,0), both bins each) is seen;
% the four bins behind it (z = 1) are unknown, the four in front of it (z = -1)
% seen empty.  Without the evidence (the thesis) the windows (0,0) and (0,-1)
% tie at P_block * P_fn^4 = 0.00152 and the first may be the one shifted onto
% empty space; with it the window over the hidden half is a block with
% P_block * P_hidden^4 = 0.623, and the shifted window (four bins seen empty:
% 0.95 * 0.001^4, less than its bins as noise) is not worth considering: probfilter
% does not send it.  Nor the windows beside them, (-1,0), (1,0), (-1,-1) and
% (1,-1): two bins each, and at least two of their six others seen empty (the
% columns beside the block's front), at most 0.95 * 0.001^2 * 0.9^4 < P_fp^2.
% (The data is what probfilter adds for this query; see the head of ../block_grouping.pl.)

:- consult('../domain.pl').
:- consult('../block_grouping.pl').

group(0,r).
column(0,0,0,2).
column(1,0,0,2).
window(0,0,0,4,0).
rays(0,0,0,0,4,0,0).
covers(0,0,0,0,0).
covers(0,0,1,0,0).

%Expected outcome:
% grouping 0.623295
% block(0,0,0,r)
