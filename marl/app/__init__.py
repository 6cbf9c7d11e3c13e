"""The application wing of marl-arena: the ``marl`` command and the run orchestration.

The roof of the import picture (see DESIGN.md): the only part of ``marl/`` that may
import ``envs/`` or ``policies/``. It asks the env registry (:mod:`envs.registry`) and the
learner registry (:mod:`policies.registry`) for everything, and knows no env or algorithm
by name.
"""
