"""A disjoint-set forest: connected groups of things that are linked pairwise.

Used to split bins into independent groupings (step III) and to gather a
scan's failures into groups of nearby blocks (scoring).  Any hashable items.
"""


class DisjointSet:
    """Union-find with path halving over hashable items."""

    def __init__(self, items=()):
        self._root = {x: x for x in items}

    def add(self, x):
        self._root.setdefault(x, x)

    def find(self, x):
        """The representative of x's group."""
        root = self._root
        while root[x] != x:
            root[x] = root[root[x]]
            x = root[x]
        return x

    def union(self, a, b):
        """Put a and b in one group."""
        self._root[self.find(a)] = self.find(b)
