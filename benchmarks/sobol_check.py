"""SALib's Sobol' estimator against the hand-written one notebook 04 used before it moved to SALib.

A one-off check, kept to show the numbers. Both estimators get the same model outputs: the
Ishigami function f = sin x1 + a sin² x2 + b x3⁴ sin x1 (a = 7, b = 0.1, x_i uniform on [−π, π]),
whose indices are known in closed form, on SALib's design (`SALib.sample.sobol.sample`: scrambled
Sobol' points, N (D + 2) rows, no second order). Both use the first-order estimator of Saltelli
et al. (2010) and the total one of Jansen (1999), with a bootstrap over the N base rows (SALib's
`SALib.analyze.sobol.analyze`: 100 resamples; the hand-written code: 200), both shown as 95 %
half-widths (1.96 bootstrap SD). They differ in two details only: SALib standardizes the outputs
over all rows first (which moves the first-order estimate, not the total one), and it divides by
the variance with ddof = 0 where the hand-written code used ddof = 1 (a factor 2N/(2N − 1)). The
script asserts that, given standardized outputs and that factor, the hand-written estimator
reproduces SALib's to rounding, and prints, per N, each one's largest error against the exact
indices. (Run once on notebook 04's fast-mode outputs too, N = 4: SALib's S_T were the
hand-written ones × 8/7 exactly; the S_i differed by up to 0.8, the hand-written estimator
being thrown off by the outputs' offset at so few rows, e.g. areas of mean 245 and SD 39 µm².)

Usage: `python benchmarks/sobol_check.py [--quick] [--seed 1]`. `--quick`: N = 2⁶ and 2¹⁰ only
(well under a second after imports); the full run goes to N = 2¹⁶.
"""

import argparse

import numpy as np
from SALib.analyze import sobol as sobol_analyze
from SALib.sample import sobol as sobol_sample
from SALib.test_functions import Ishigami

A, B = 7.0, 0.1
PROBLEM = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-np.pi, np.pi]] * 3}


def ishigami_exact(a=A, b=B):
    """Exact first-order and total indices of the Ishigami function."""
    v1 = 0.5 * (1.0 + b * np.pi**4 / 5.0) ** 2
    v2 = a**2 / 8.0
    v13 = b**2 * np.pi**8 * 8.0 / 225.0
    var = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / var, np.array([v1 + v13, v2, v13]) / var


# The notebook's hand-written estimator (as it was), on its layout: rows A, B, A_B^1, …, A_B^k.
def sobol_indices(f, n, k):
    """First-order (Saltelli 2010) and total (Jansen 1999) indices from outputs f of the design."""
    fa, fb, fab = f[:n], f[n:2 * n], f[2 * n:].reshape(k, n)
    var = np.var(np.concatenate([fa, fb]), ddof=1)
    first = np.mean(fb * (fab - fa), axis=1) / var
    total = 0.5 * np.mean((fa - fab) ** 2, axis=1) / var
    return first, total


def bootstrap(f, n, k, rng, repeats=200):
    """Bootstrap (over the n base rows) standard errors of the first and total indices."""
    fa, fb, fab = f[:n], f[n:2 * n], f[2 * n:].reshape(k, n)
    draws = []
    for _ in range(repeats):
        pick = rng.integers(0, n, n)
        resampled = np.concatenate([fa[pick], fb[pick], fab[:, pick].ravel()])
        draws.append(sobol_indices(resampled, n, k))
    draws = np.array(draws)  # (repeats, 2, k)
    return draws.std(axis=0)


def to_handwritten_layout(y, n, k):
    """SALib's rows (per base row: A, A_B^1, …, A_B^k, B) reordered as A, B, A_B^1, …, A_B^k."""
    y = y.reshape(n, k + 2)
    return np.concatenate([y[:, 0], y[:, -1], y[:, 1:-1].T.ravel()])


def compare(n, seed):
    k = PROBLEM["num_vars"]
    x = sobol_sample.sample(PROBLEM, n, calc_second_order=False, seed=seed)
    y = Ishigami.evaluate(x, A, B)
    salib = sobol_analyze.analyze(PROBLEM, y, calc_second_order=False, seed=seed)
    f = to_handwritten_layout(y, n, k)
    first, total = sobol_indices(f, n, k)
    err = bootstrap(f, n, k, np.random.default_rng(seed))
    # The two details in which SALib differs: standardized outputs, variance with ddof = 0.
    z = (f - f.mean()) / f.std()
    first_z, total_z = (s * 2 * n / (2 * n - 1) for s in sobol_indices(z, n, k))
    residual = max(np.abs(first_z - salib["S1"]).max(), np.abs(total_z - salib["ST"]).max())
    assert residual < 1e-10, residual
    return salib, (first, total, err), residual


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 2^6 and 2^10 only")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    ns = [2**6, 2**10] if args.quick else [2**6, 2**8, 2**10, 2**12, 2**14, 2**16]
    exact_first, exact_total = ishigami_exact()
    names = PROBLEM["names"]

    print(f"Ishigami (a = {A}, b = {B}); design: SALib.sample.sobol, N (D + 2) rows, "
          f"seed {args.seed}")
    print(f"{'N':>6s} {'runs':>7s}  {'max|S−exact|':>21s}  {'max|S_T−exact|':>21s}  "
          f"{'max|SALib−hand|':>17s}  {'reproduced':>10s}")
    print(f"{'':>6s} {'':>7s}  {'SALib':>10s} {'hand':>10s}  {'SALib':>10s} {'hand':>10s}  "
          f"{'S':>8s} {'S_T':>8s}  {'(resid.)':>10s}")
    for n in ns:
        salib, (first, total, _), residual = compare(n, args.seed)
        worst = [np.abs(a - b).max() for a, b in ((salib["S1"], exact_first), (first, exact_first),
                                                  (salib["ST"], exact_total), (total, exact_total))]
        print(f"{n:6d} {n * (len(names) + 2):7d}  {worst[0]:10.4f} {worst[1]:10.4f}  "
              f"{worst[2]:10.4f} {worst[3]:10.4f}  {np.abs(salib['S1'] - first).max():8.1e} "
              f"{np.abs(salib['ST'] - total).max():8.1e}  {residual:10.1e}")

    n = ns[-1]
    salib, (first, total, err), _ = compare(n, args.seed)
    print(f"\nAt N = {n}, ± 95 % half-widths (1.96 bootstrap SD)")
    print(f"{'':4s} {'exact S':>8s} {'SALib S':>16s} {'hand S':>16s}   "
          f"{'exact S_T':>9s} {'SALib S_T':>16s} {'hand S_T':>16s}")
    for j, name in enumerate(names):
        print(f"{name:4s} {exact_first[j]:8.4f} {salib['S1'][j]:8.4f} ± {salib['S1_conf'][j]:5.3f} "
              f"{first[j]:8.4f} ± {1.96 * err[0, j]:5.3f}   {exact_total[j]:9.4f} "
              f"{salib['ST'][j]:8.4f} ± {salib['ST_conf'][j]:5.3f} "
              f"{total[j]:8.4f} ± {1.96 * err[1, j]:5.3f}")

if __name__ == "__main__":
    main()
