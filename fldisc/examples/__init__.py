"""Ready-made systems: the paper's Example 1 and a gallery, each an immutable :class:`Example`.

Vehicles (:mod:`.vehicles`): :func:`pvtol`, :func:`unicycle`, :func:`kinematic_car`; robots
(:mod:`.robots`): :func:`flexible_joint`, :func:`two_link_arm`, and two systems that are not
feedback linearizable, :func:`cart_pole` and :func:`ball_and_beam`; a process system,
:func:`two_tanks`; and systems built to exercise the package (:mod:`.process`): :func:`lander`
(a state named h), :func:`two_masses` (states p1, v1, …), :func:`curved_chain` (states z1, …, of
any length) and :func:`exp_sqrt_chain`.

:func:`make_example` makes an Example of your own system (outputs, parameter values, x0, h, T,
poles or a gain), for the explorers of :mod:`fldisc.widgets`.

Over the whole gallery (``fldisc.examples.catalog``): :func:`gallery`, every Example by name; and
:func:`flatness_table` (``fldisc.examples.flatness_verdicts``), Grizzle's verdict beside the
forward-flatness verdict for every scheme of the book (:func:`book_schemes`).
"""

from ._base import FACTORY_CACHE, SCHEMES, Example, make_example
from .catalog import GALLERY, gallery
from .flatness_verdicts import FlatnessRow, FlatnessTable, book_schemes, flatness_table
from .paper import paper_example
from .process import curved_chain, exp_sqrt_chain, lander, two_masses, two_tanks
from .robots import ball_and_beam, cart_pole, flexible_joint, two_link_arm
from .vehicles import kinematic_car, pvtol, unicycle

__all__ = ["FACTORY_CACHE", "Example", "FlatnessRow", "FlatnessTable", "GALLERY", "SCHEMES", "ball_and_beam",
           "book_schemes", "cart_pole", "curved_chain", "exp_sqrt_chain", "flatness_table", "flexible_joint", "gallery",
           "kinematic_car", "lander", "make_example", "paper_example", "pvtol", "two_link_arm", "two_masses",
           "two_tanks", "unicycle"]
