"""The gallery: every ready-made system of :mod:`fldisc.examples`, by name."""

from .paper import paper_example
from .process import curved_chain, exp_sqrt_chain, lander, two_masses, two_tanks
from .robots import ball_and_beam, cart_pole, flexible_joint, two_link_arm
from .vehicles import kinematic_car, pvtol, unicycle

#: The gallery, by name: every function returns an Example with default arguments.
GALLERY = {"paper Example 1": paper_example, "PVTOL": pvtol, "unicycle": unicycle,
           "kinematic car": kinematic_car, "flexible joint": flexible_joint, "two-link arm": two_link_arm,
           "cart-pole": cart_pole, "ball and beam": ball_and_beam, "two tanks": two_tanks,
           "lander": lander, "two masses": two_masses, "curved chain": curved_chain,
           "exp-sqrt chain": exp_sqrt_chain}


def gallery(linearizable_only: bool = False) -> dict:
    """{name: Example} for every system of the gallery (only the feedback-linearizable ones when
    ``linearizable_only``).

    Parameters
    ----------
    linearizable_only : bool, optional
        Leave out the systems without a linearization (default False).

    Returns
    -------
    dict
        {name: Example}, in the order of ``GALLERY``; each built with its default arguments
        (and remembered by its function).

    See Also
    --------
    fldisc.examples.make_example : An Example of one's own system.
    fldisc.widgets.explorer : The live explorer of an example.

    Examples
    --------
    >>> import fldisc as fd
    >>> everything, linearizable = fd.examples.gallery(), fd.examples.gallery(linearizable_only=True)
    >>> sorted(set(everything) - set(linearizable))
    ['ball and beam', 'cart-pole']
    """
    out = {name: make() for name, make in GALLERY.items()}
    return {k: v for k, v in out.items() if v.is_linearizable or not linearizable_only}


__all__ = ["GALLERY", "gallery"]
