"""Matplotlib figures of the hydrodynamic analysis (paper Figs. 4, 5, 6 and 8).

Each function takes the finished analysis from ``ase_needles.analysis`` (or its
``results``), draws into ``ax`` (a new figure when ``None``) and returns the axes.
Lengths are labelled in units of ``length_unit`` (``"L"``, the needle length, by
default: the scenes of ``needle_gas`` have ``L = 1``); velocities and energies are in the
simulation's reduced units. Grid plots assume an orthorhombic box.

- ``plot_flow_field``: arrows of the flow velocity in one layer of cells (Fig. 4);
- ``plot_density_map``: the cell densities relative to the mean in one layer (Fig. 6);
- ``plot_flow_ratio``: ``S`` against collisions per particle (Fig. 5a);
- ``plot_density_moment``: the density second moment relative to its initial value;
- ``plot_order_histogram``: histograms of ``Q`` with the random-orientation prediction
  (Fig. 8);
- ``plot_temperatures``: ``T_tr`` and ``T_rot`` against time (Fig. 5b).
"""

import numpy as np

_AXIS = {"x": 0, "y": 1, "z": 2}


def _results(analysis):
    return getattr(analysis, "results", analysis)


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(5.5, 4.5), layout="constrained")
    return ax


def _abscissa(r):
    """Collisions per particle where frames carry them, else time."""
    cpp = np.asarray(r.collisions_per_particle)
    if np.all(np.isfinite(cpp)):
        return cpp, "collisions per particle"
    return np.asarray(r.time), "time (reduced units)"


def _frame_label(r, frame):
    cpp = r.collisions_per_particle[frame]
    if np.isfinite(cpp):
        return f"{cpp:.0f} collisions/particle"
    return f"t = {r.time[frame]:.4g}"


def _layer(field, normal, layer):
    """A 2D slice (in-plane axes in increasing order) of a (*cells, ...) array, or the
    mean over the layers when ``layer="mean"``."""
    d = _AXIS[normal]
    if layer == "mean":
        with np.errstate(invalid="ignore"):
            return np.nanmean(field, axis=d)
    if layer is None:
        layer = field.shape[d] // 2
    return np.take(field, layer, axis=d)


def _where(layer, normal, cells):
    if layer == "mean":
        return f"mean over {normal}"
    if layer is None:
        layer = cells[_AXIS[normal]] // 2
    return f"cell layer {layer} along {normal}"


def _plane(normal):
    return [k for k in "xyz" if k != normal]


def plot_flow_field(analysis, frame=-1, normal="z", layer=None, ax=None, length_unit="L"):
    """Arrows of the flow velocity ``U`` in a layer of cells (paper Fig. 4).

    Parameters
    ----------
    analysis : HydrodynamicFields or its results
        Run with ``store_fields=True``.
    frame : int
        Index into the analysed frames.
    normal : "x", "y" or "z"
        The layer is perpendicular to this axis; arrows show the two in-plane
        components, coloured by the in-plane speed.
    layer : int, "mean" or None
        Cell layer along ``normal`` (the middle one by default), or the average over
        all layers.
    ax : matplotlib Axes, optional
    length_unit : str
        Unit written on the position axes.
    """
    r = _results(analysis)
    ax = _axes(ax)
    u = _layer(r.flow_velocity[frame], normal, layer)
    a, b = _plane(normal)
    ua, ub = u[..., _AXIS[a]], u[..., _AXIS[b]]
    h = np.asarray(r.cell_size)
    ca = (np.arange(u.shape[0]) + 0.5) * h[_AXIS[a]]
    cb = (np.arange(u.shape[1]) + 0.5) * h[_AXIS[b]]
    A, B = np.meshgrid(ca, cb, indexing="ij")
    speed = np.hypot(ua, ub)
    q = ax.quiver(A, B, ua, ub, speed, cmap="viridis", pivot="middle", angles="xy")
    cbar = ax.figure.colorbar(q, ax=ax)
    cbar.set_label(f"in-plane flow speed $|U_{a}, U_{b}|$ (reduced units)")
    ax.set_xlim(0, u.shape[0] * h[_AXIS[a]])
    ax.set_ylim(0, u.shape[1] * h[_AXIS[b]])
    ax.set_aspect("equal")
    ax.set_xlabel(f"{a} ({length_unit})")
    ax.set_ylabel(f"{b} ({length_unit})")
    where = _where(layer, normal, r.flow_velocity.shape[1:4])
    ax.set_title(f"flow field, {where}, {_frame_label(r, frame)}", fontsize="medium")
    return ax


def plot_density_map(analysis, frame=-1, normal="z", layer=None, ax=None, length_unit="L",
                     vmax=None):
    """Cell densities relative to the mean, ``n_c / <n>``, in a layer (paper Fig. 6).

    Parameters are those of ``plot_flow_field``; ``vmax`` caps the colour scale (the
    same cap makes maps of different frames comparable).
    """
    r = _results(analysis)
    ax = _axes(ax)
    n = np.asarray(r.density[frame])
    rel = _layer(n / np.mean(n), normal, layer)
    a, b = _plane(normal)
    h = np.asarray(r.cell_size)
    extent = (0, rel.shape[0] * h[_AXIS[a]], 0, rel.shape[1] * h[_AXIS[b]])
    im = ax.imshow(rel.T, origin="lower", extent=extent, cmap="magma", vmin=0,
                   vmax=vmax, interpolation="nearest")
    cbar = ax.figure.colorbar(im, ax=ax)
    cbar.set_label(r"density relative to the mean, $n_c / \langle n \rangle$")
    ax.set_xlabel(f"{a} ({length_unit})")
    ax.set_ylabel(f"{b} ({length_unit})")
    where = _where(layer, normal, n.shape)
    ax.set_title(f"density, {where}, {_frame_label(r, frame)}", fontsize="medium")
    return ax


def plot_flow_ratio(analysis, ax=None, label=None, **style):
    """``S`` (flow over internal kinetic energy) against collisions per particle
    (paper Fig. 5a)."""
    r = _results(analysis)
    ax = _axes(ax)
    x, xlabel = _abscissa(r)
    ax.plot(x, r.S, marker="o", ms=3, label=label or "simulation", **style)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(r"$S = \sum_c \frac{m}{2} n_c U_c^2 \,/\, \sum_c n_c T^H_c$")
    ax.set_title("kinetic energy of the flow over internal energy", fontsize="medium")
    ax.legend()
    return ax


def plot_density_moment(analysis, ax=None, label=None, **style):
    """Second moment of the density fluctuations relative to its initial value, against
    collisions per particle, with the level of an uncorrelated homogeneous gas."""
    r = _results(analysis)
    ax = _axes(ax)
    x, xlabel = _abscissa(r)
    ax.plot(x, r.ratio, marker="o", ms=3, label=label or "simulation", **style)
    ax.axhline(r.ideal / r.second_moment[0], color="k", ls="--", lw=1,
               label="uncorrelated gas, $(K-1)/N$")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(r"$M_2 / M_2(0)$,  $M_2 = \langle (n_c - \langle n \rangle)^2 \rangle"
                  r" / \langle n \rangle^2$")
    ax.set_title("second moment of the density fluctuations", fontsize="medium")
    ax.legend()
    return ax


def plot_order_histogram(analysis, frames=(0, -1), ax=None):
    """Histograms of ``Q`` for some frames with the random-orientation prediction
    (paper Fig. 8)."""
    r = _results(analysis)
    ax = _axes(ax)
    edges = np.asarray(r.edges)
    for f in frames:
        ax.stairs(r.counts[f], edges, label=_frame_label(r, f), lw=1.5)
    ax.stairs(r.predicted[frames[0]], edges, color="k", ls="--", lw=1,
              label="random orientations (theory)")
    ax.set_xlabel(r"$Q = (3 (\mathbf{u} \cdot \mathbf{e})^2 - 1) / 2$")
    ax.set_ylabel("needles per bin")
    ax.set_xlim(edges[0], edges[-1])
    ax.set_title("alignment of needle axes", fontsize="medium")
    ax.legend()
    return ax


def plot_temperatures(analysis, ax=None):
    """``T_tr`` and ``T_rot`` relative to the initial ``T_tr``, against time, on
    logarithmic axes (paper Fig. 5b)."""
    r = _results(analysis)
    ax = _axes(ax)
    t0 = r.T_tr[0]
    t = np.asarray(r.time)
    keep = t > 0
    ax.loglog(t[keep], r.T_tr[keep] / t0, label=r"$T_{tr}$")
    if np.any(np.isfinite(r.T_rot)):
        ax.loglog(t[keep], r.T_rot[keep] / t0, label=r"$T_{rot}$")
    ax.set_xlabel("time (reduced units)")
    ax.set_ylabel(r"temperature / $T_{tr}(0)$")
    ax.legend()
    return ax
