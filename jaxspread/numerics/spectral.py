"""Trigonometric interpolation bases for one meridian segment of an axisymmetric contour.

A segment carries `n + 1` nodes at fixed parameter values θ_j (equispaced). Nodal data of
even parity across the symmetry axis (z, u_z, f_z) and of odd parity (r, u_r, f_r) are
represented by trigonometric series whose symmetry matches the reflection of the contour
across the axis (docs/numerics.md §6: "densities reflected across the axis with the right
parity"), so interpolation, differentiation and integration are spectrally accurate on a
smooth curve, including at the poles.

Two bases cover every contour jaxspread needs:
- `AxisBasis`: one end on the axis (pole or disk centre), the other end free (the contact
  line). θ_j = (π/2)(1 − j/n); node 0 is on the axis, node n is the contact line. Even data
  use cos(2kθ), odd data cos((2k+1)θ): Chebyshev polynomials of σ = cos θ, i.e. the arc-length
  fraction from the axis, so the nodes are Chebyshev–Lobatto points, clustered (∝ 1/n²) at
  the contact line, where the protrusion and adhesion stresses live.
- `PolesBasis`: both ends on the axis (a free drop, pole to pole). θ_j = πj/n; even data
  use cos(kθ), odd data sin(kθ); nodes are uniform in arc length.

Everything here is numpy, computed once per resolution: the matrices are constants of the
jit-compiled solver. `modes` also accepts jax arrays for evaluation at moving points.
"""

import numpy as np


class TrigBasis:
    """Interface shared by the two bases (not instantiated directly)."""

    n: int
    theta: np.ndarray
    axis_nodes: tuple
    theta_axis: float  # parameter of node 0 (on the axis)
    direction: float  # +1 if arc length grows with θ, −1 if it decreases

    def even_k(self):
        raise NotImplementedError

    def odd_k(self):
        raise NotImplementedError

    def odd_is_sine(self):
        raise NotImplementedError

    def grading(self, theta):
        """Arc-length fraction s/L of the node at parameter θ."""
        raise NotImplementedError

    def speed_weight(self, theta, xp=np):
        """w(θ) with |dx/dθ| = w(θ)·q(θ), q smooth and even: sin θ (Axis) or 1 (Poles)."""
        raise NotImplementedError

    def weighted_antiderivative_from_axis(self, theta, xp=np):
        """∫_{θ_axis}^{θ} w(θ')·mode_k(θ') dθ' for each even mode (len(θ), n_even)."""
        raise NotImplementedError

    # ---- generic machinery --------------------------------------------------------------
    def modes(self, theta, parity, deriv=0, xp=np):
        """Basis functions (len(θ), n_modes) or their θ-derivatives, for "even"/"odd" data."""
        theta = xp.asarray(theta)[..., None]
        if parity == "even":
            k = np.asarray(self.even_k(), dtype=float)
            sine = False
        else:
            k = np.asarray(self.odd_k(), dtype=float)
            sine = self.odd_is_sine()
        k = k.reshape((1,) * (theta.ndim - 1) + (-1,))
        arg = k * theta
        # d^j/dθ^j of cos and sin cycle with period 4.
        phase = deriv % 4 + (1 if sine else 0) * 3
        value = (xp.cos, xp.sin)[phase % 2](arg)
        sign = (1.0, -1.0, -1.0, 1.0)[phase % 4]
        return (sign * k**deriv) * value

    def data_nodes(self, parity):
        """Indices of the nodes that carry independent values for this parity."""
        if parity == "even":
            return np.arange(self.n + 1)
        return np.array([j for j in range(self.n + 1) if j not in self.axis_nodes])

    def coefficients(self, parity):
        """Matrix (n_modes, n + 1) mapping nodal values to series coefficients."""
        nodes = self.data_nodes(parity)
        v = self.modes(self.theta[nodes], parity)
        c = np.zeros((v.shape[1], self.n + 1))
        c[:, nodes] = np.linalg.inv(v)
        return c

    def matrix(self, theta, parity, deriv=0):
        """Matrix (len(θ), n + 1) mapping nodal values to values (or θ-derivatives) at θ."""
        return self.modes(np.asarray(theta, dtype=float), parity, deriv) @ self.coefficients(
            parity
        )



class AxisBasis(TrigBasis):
    """Segment from the axis (node 0) to a free end (node n), Chebyshev in arc length.

    Node j sits at arc-length fraction G(θ_j) = F(cos θ_j) from the axis, with
    F(x) = tan(γx)/tan(γ) (F(x) = x for γ = 0: Chebyshev–Lobatto points). Any odd, smooth F
    keeps the representation spectral; `stretch` γ ∈ [0, π/2) widens the finest spacing at the
    free end by F'(1) = 2γ/sin 2γ (2.2 for γ = 1), which relaxes the explicit time-step limit
    there, at the price of denser nodes near the axis (F'(0) = γ/tan γ).
    """

    def __init__(self, n, stretch=0.0):
        if n < 4:
            raise ValueError(f"AxisBasis needs n >= 4 intervals, got {n}")
        if not 0.0 <= stretch < 1.5:
            raise ValueError(f"AxisBasis stretch must lie in [0, 1.5), got {stretch}")
        self.stretch = float(stretch)
        self.n = int(n)
        self.theta = 0.5 * np.pi * (1.0 - np.arange(n + 1) / n)
        self.axis_nodes = (0,)
        self.theta_axis = 0.5 * np.pi
        self.direction = -1.0

    def even_k(self):
        return 2 * np.arange(self.n + 1)

    def odd_k(self):
        return 2 * np.arange(self.n) + 1

    def odd_is_sine(self):
        return False

    def grading(self, theta):
        x = np.cos(theta)
        g = self.stretch
        return x if g == 0.0 else np.tan(g * x) / np.tan(g)

    # The contact-line end is degenerate: s = L cos θ makes dx/dθ vanish there, so the
    # speed is |dx/dθ| = sin θ · q(θ) with q smooth (the node's normal and curvature come
    # from higher derivatives, see `geometry`).
    degenerate_end = True

    def speed_weight(self, theta, xp=np):
        return xp.sin(theta)

    def weighted_antiderivative_from_axis(self, theta, xp=np):
        theta = xp.asarray(theta)[..., None]
        k = np.asarray(self.even_k(), dtype=float).reshape((1,) * (theta.ndim - 1) + (-1,))

        def prim(t):  # ∫ cos(kθ) sin θ dθ = −½[cos((k+1)θ)/(k+1) − cos((k−1)θ)/(k−1)]
            return -0.5 * (xp.cos((k + 1) * t) / (k + 1) - xp.cos((k - 1) * t) / (k - 1))

        return prim(theta) - prim(self.theta_axis)

    def oversampled(self):
        return AxisBasis(2 * self.n, self.stretch)


class PolesBasis(TrigBasis):
    """Closed meridian from the top pole (node 0) to the bottom pole (node n), Fourier."""

    def __init__(self, n):
        if n < 4:
            raise ValueError(f"PolesBasis needs n >= 4 intervals, got {n}")
        self.n = int(n)
        self.theta = np.pi * np.arange(n + 1) / n
        self.axis_nodes = (0, n)
        self.theta_axis = 0.0
        self.direction = 1.0

    def even_k(self):
        return np.arange(self.n + 1)

    def odd_k(self):
        return np.arange(1, self.n)

    def odd_is_sine(self):
        return True

    def grading(self, theta):
        return theta / np.pi

    degenerate_end = False

    def speed_weight(self, theta, xp=np):
        return xp.ones_like(xp.asarray(theta))

    def weighted_antiderivative_from_axis(self, theta, xp=np):
        theta = xp.asarray(theta)[..., None]
        k = np.asarray(self.even_k(), dtype=float).reshape((1,) * (theta.ndim - 1) + (-1,))
        safe_k = np.where(k == 0, 1.0, k)
        return xp.where(k == 0, (theta - self.theta_axis) * np.ones_like(k), xp.sin(k * theta) / safe_k)

    def oversampled(self):
        return PolesBasis(2 * self.n)
