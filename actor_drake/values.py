"""Values that Drake holds in abstract state and ports."""


class SharedOnCopy:
    """A value never changed in place once made (an update makes a new one), so a deep
    copy may be the object itself: Drake deep-copies abstract state at every step and
    every cache fill, and the planner's states copy their parts when they change."""

    __slots__ = ()

    def __deepcopy__(self, memo):
        return self
