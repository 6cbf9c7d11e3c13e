"""Learners and acting policies of marl-arena behind one small interface (``act`` / ``save`` / ``load``)."""
