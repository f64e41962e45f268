% DupLog step III: block grouping (thesis 5.2, algorithm 1, table 5.1).
%
% Bins -> 2x2 blocks.  The query "grouping" asks for the most probable grouping
% of a group of bins D' of one colour in one block layer, given the blocks R
% found before (algorithm 1's mostLikelyGrouping(D', R)): problog_max, the set
% of probabilistic facts below that makes grouping true with the largest
% product of probabilities (facts not used cost nothing).
%
% Table 5.1 with these parameters: a window with N of its 8 bins seen is a
% block with P_block * P_fn^(8-N), its bins are noise with P_fp^N:
%   N = 8: 0.95     vs 2.6e-14      N = 3: 3.0e-4  vs 8.0e-6
%   N = 7: 0.19     vs 1.3e-12      N = 2: 6.1e-5  vs 4.0e-4   (noise wins)
%   N = 6: 0.038    vs 6.4e-11      N = 1: 1.2e-5  vs 0.02
%
% The data of a query (coordinates in bins; added by probfilter, never written here):
%   group(L, C).              the query holds bins of colour C in block layer L
%   column(X, Z, L, N).       column (X, Z) of layer L holds N (1 or 2) of those bins
%   window(X, Z, L, N, T).    the 2x2x2 window with lowest bin (X, Z) holds N bins;
%                             T of its four columns cannot be a new block's: taken by
%                             a block of R (CR7) or outside grid G (CR1)
%   covers(QX, QZ, X, Z, L).  window (QX, QZ) contains column (X, Z)
%   overlap(X1, Z1, X2, Z2, L).  two windows share a column
%   rays(X, Z, L, E, H, F, S).  evidence from free space (when the scan gives it): of the
%                             window's 8 - N missing bins, E were seen empty (depth rays
%                             passed through them), H are unknown (no ray reached them,
%                             next to no point in them) and F faint (points of colour C,
%                             too few for a bin), the others hold points of another colour;
%                             of its N bins, S were seen through all the same (their points
%                             came from a view the refinement left misplaced)
% Positions: these rules relate coordinates and layers of data facts to each
% other and never read one absolutely; what depends on an absolute position
% (CR1's bound, in T) comes as data.  So a query moved by any offset, its data
% with it, has the same ground program, moved.  And grouping is a conjunction
% over columns (each explained) and pairs of overlapping windows, so it holds
% for a group when it holds for each of its columns given the windows over
% it.  probfilter asks it so, each column relative to itself, and keeps the
% ground programs of columns that recur: keep to both when changing a rule.
% Examples with their expected outcome: kb/examples/.

% --- parameters (thesis 5.2) -------------------------------------------------
param(p_block, 0.95).    % a group of bins is a 2x2 Duplo block
param(p_fn, 0.2).        % a bin of a block is missing (false negative)
param(p_fp, 0.02).       % a bin is noise (false positive)
% Beyond the thesis, when the scan gives evidence from free space (rays/7):
% a missing bin of a block is weighed by what the depth rays say of it.
param(p_hidden, 0.9).    % ... no ray reached it: nothing could be seen of a block
                         % there; near 1, so hidden halves of blocks cost little
param(p_faint, 0.9).     % ... it holds a few points of the block's colour (partly
                         % hidden, too few for a bin): as good as hidden
param(p_seen_empty, 0.001).  % ... rays passed through it: a block cannot be there,
                         % short of a misaligned view (far below P_fn); the same for
                         % a bin of the block that holds points the rays saw through
% A missing bin that holds points of another colour costs P_fn, as in the thesis.
bins_per_block(8).       % CR2: a 2x2 block fills 2 x 2 x 2 bins

% --- candidate blocks ----------------------------------------------------------
% A window holding N bins is worth considering only if, as a block, it is more
% probable than its N bins as noise (table 5.1: N >= 3 here).  This prunes
% nothing the optimum could use: replacing such a block by noise on its bins is
% more probable and frees its columns.  probfilter sends only the windows
% worth/1 admits.
worth(N) :-
    param(p_block, PB), param(p_fn, PF), param(p_fp, PN), bins_per_block(M),
    between(1, M, N), PB * PF ** (M - N) > PN ** N.

% The probability of a block holding N of its bins (P_block * P_fn^(8-N)), and
% of the N bins of a column being noise (P_fp^N).
block_probability(N, P) :-
    bins_per_block(M), between(1, M, N), param(p_block, PB), param(p_fn, PF),
    P is PB * PF ** (M - N).
noise_probability(N, P) :- bins_per_column(M), between(1, M, N), param(p_fp, PN), P is PN ** N.
bins_per_column(2).

% A window holding N bins is a candidate block with probability P when it is
% worth considering.
candidate_probability(N, P) :- worth(N), block_probability(N, P).

% With evidence from free space: a window holding N bins, of its missing bins
% E seen empty, H unknown and F faint, and S of its bins seen through, is a
% block with P_block * P_seen_empty^(E+S) * P_hidden^H * P_faint^F *
% P_fn^(8-N-E-H-F); worth considering (worth_seen/5) when that is more
% probable than its N bins as noise.  A block whose back half is hidden
% (N = 4, H = 4) then costs 0.95 * 0.9^4 = 0.62, the same bins taken with
% four bins seen empty 1e-12: step III no longer shifts a block onto empty
% space, nor onto bins that rays of other views saw through.  These are asked
% with every count bound (a window's), so they are computed, not tabled:
% probfilter asks worth_seen/5 once for each combination of counts it meets
% (and keeps the answer, as it keeps worth/1's).
seen_probability(N, E, H, F, S, P) :-
    bins_per_block(M), O is M - N - E - H - F, O >= 0, S =< N,
    param(p_block, PB), param(p_fn, PN), param(p_seen_empty, PE), param(p_hidden, PH),
    param(p_faint, PF), P is PB * PE ** (E + S) * PH ** H * PF ** F * PN ** O.
worth_seen(N, E, H, F, S) :- seen_probability(N, E, H, F, S, P), param(p_fp, PN), P > PN ** N.

% These do not depend on a query's data: evaluated once, when the knowledge
% base loads, and kept as facts.
static(worth, 1).
static(block_probability, 2).
static(noise_probability, 2).
static(candidate_probability, 2).

% --- probabilistic facts ---------------------------------------------------------
% block(X, Z, L, C): the window with lowest bin (X, Z) of layer L is a 2x2 block
% of colour C; each of its 8 - N missing bins is a false negative.  Candidates
% are the windows worth considering that lie inside G (CR1) on no column of an
% earlier block (CR7 against R): T = 0.
% (The rules below ask for block/4 and noise/4 with all arguments bound, C the
% query's colour.)
% Without evidence from free space every missing bin is a false negative
% (the thesis); with it, each is weighed by what the rays saw (rays/7).
P :: block(X, Z, L, C) :- window(X, Z, L, N, 0), \+ rays(X, Z, L, _, _, _, _), candidate_probability(N, P).
P :: block(X, Z, L, C) :-
    window(X, Z, L, N, 0), rays(X, Z, L, E, H, F, S), worth_seen(N, E, H, F, S),
    seen_probability(N, E, H, F, S, P).

% noise(X, Z, L, C): the N bins of column (X, Z) are noise, each a false positive.
% (A block fills whole columns of its layer, so a column's bins are either all
% part of one block or all noise.)
P :: noise(X, Z, L, C) :- column(X, Z, L, N), noise_probability(N, P).

% --- the grouping ------------------------------------------------------------------
% Every bin of D' is explained: part of a block, or noise.
explained(X, Z, L, C) :- noise(X, Z, L, C).
explained(X, Z, L, C) :- covers(QX, QZ, X, Z, L), block(QX, QZ, L, C).
unexplained :- group(L, C), column(X, Z, L, _), \+ explained(X, Z, L, C).

% CR7: two blocks never share bins.
overlapping :-
    group(L, C), overlap(X1, Z1, X2, Z2, L), block(X1, Z1, L, C), block(X2, Z2, L, C).

% The query: mostLikelyGrouping(D', R) of algorithm 1.
grouping :- \+ unexplained, \+ overlapping.
