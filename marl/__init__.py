"""marl-arena core: floor plans, the Pymunk arena, the shared motion model, rendering, MDPs."""

__version__ = "0.1.0"
