"""marl-arena's own warning category (the test suite turns it into errors)."""


class MarlWarning(UserWarning):
    """A warning raised by marl-arena itself."""
