"""Time the ring's H2 designs: the reduced CARE by Laub's Schur method against scipy's QZ route, and the N = 40 SDP.

mixed-traffic's ring (OVM alpha 0.6, beta 0.9, s* = 20 m, weights (0.01, 0.05, 0.1)) with two CAVs
N/2 apart. For each N: the reduced CARE alone by Laub's method (the route of
:func:`symplatoon.ring.h2.ring_h2`) and by :func:`scipy.linalg.solve_continuous_are` (QZ on the
``2n + m`` extended pencil), their ratio, and the whole design (the CARE, the Lyapunov equation of
the objective, the closed loop's eigenvalues). Then the N = 40 SDP (SCS) against the reduced
Riccati design, with the published optimum. Targets: N = 200 under 10 s, the N = 40 SDP under 60 s.

    python benchmarks/bench_ring_design.py [--big | --sizes N ...] [--qz-max 300] [--peers] [--threads 1]

``--big`` adds N = 400, 600, 800, 1000 (the Schur route takes minutes at N = 1000; scipy's QZ runs
up to ``--qz-max`` only). ``--peers`` adds two other routes to the CARE: Newton-Kleinman started
from the N/2 ring's gain (mapped by the offset from each CAV) and the matrix sign function of the
Hamiltonian (determinant scaling), each with its step count. ``--smoke`` (the smoke test,
tests/test_benchmarks.py) runs N = 20 and the N = 8 SDP.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.linalg
from threadpoolctl import threadpool_limits

from symplatoon.models import ovm
from symplatoon.ring.h2 import RingWeights, _care_schur, ring_h2
from symplatoon.ring.plant import RingRoad

WEIGHTS = RingWeights(0.01, 0.05, 0.1)
#: soc-ucsd/mixed-traffic, _data/Objective Value Comparison/18-Sep-2019_Comparison_OVM_AVnumber_2_gammaType_1.mat
PUBLISHED_UNIFORM = {8: 0.43475991029120575, 40: 2.452298999997113}


def ring(n: int) -> RingRoad:
    return RingRoad(n, (0, n // 2), hdv=ovm(s_min=5, s_max=35), s_eq=20.0)


def care_data(n: int):
    plant = ring(n).plant
    reduced = plant.reduced()
    Q_r = reduced.T.T @ WEIGHTS.state_weight(n) @ reduced.T
    return plant, reduced, Q_r, WEIGHTS.input_weight(2)


def timed(run):
    start = time.perf_counter()
    value = run()
    return value, time.perf_counter() - start


def newton_kleinman(reduced, Q_r, R, K, tol=1e-10, max_steps=50):
    """Newton-Kleinman from the stabilizing gain ``K`` (reduced coordinates): one Lyapunov equation per step."""
    for step in range(1, max_steps + 1):
        A_cl = reduced.A - reduced.B @ K
        X = scipy.linalg.solve_continuous_lyapunov(A_cl.T, -(Q_r + K.T @ R @ K))
        K_next = np.linalg.solve(R, reduced.B.T @ (X + X.T) / 2)
        change = np.linalg.norm(K_next - K) / np.linalg.norm(K_next)
        K = K_next
        if change < tol:
            break
    return K, step


def embedded_gain(n: int, plant) -> np.ndarray:
    """The N/2 ring's optimal gain, each CAV's row mapped by the offset from it (zero beyond the small ring)."""
    small = n // 2
    K_small = ring_h2(ring(small).plant, WEIGHTS).K
    K = np.zeros((2, 2 * n))
    for row, (c_small, c) in enumerate(zip((0, small // 2), plant.cav_positions)):
        for offset in range(-(small // 2) + 1, small // 2 + 1):
            src, dst = (c_small + offset) % small, (c + offset) % n
            K[row, 2 * dst:2 * dst + 2] = K_small[row, 2 * src:2 * src + 2]
    return K


def sign_care(reduced, Q_r, R, tol=1e-12, max_steps=100):
    """The CARE from the matrix sign function of the Hamiltonian (Roberts 1971; determinant scaling)."""
    n = reduced.A.shape[0]
    G = reduced.B @ np.linalg.solve(R, reduced.B.T)
    Z = np.block([[reduced.A, -G], [-Q_r, -reduced.A.T]])
    for step in range(1, max_steps + 1):
        c = np.exp(np.linalg.slogdet(Z)[1] / (2 * n))
        Z_next = 0.5 * (Z / c + c * np.linalg.inv(Z))
        change = np.linalg.norm(Z_next - Z, 1) / np.linalg.norm(Z_next, 1)
        Z = Z_next
        if change < tol:
            break
    eye = np.eye(n)
    X = np.linalg.lstsq(np.vstack([Z[:n, n:], Z[n:, n:] + eye]), -np.vstack([Z[:n, :n] + eye, Z[n:, :n]]),
                        rcond=None)[0]
    X = (X + X.T) / 2
    residual = reduced.A.T @ X + X @ reduced.A - X @ G @ X + Q_r
    scale = np.linalg.norm(Q_r) + np.linalg.norm(X) * (2 * np.linalg.norm(reduced.A) + np.linalg.norm(G @ X))
    return np.linalg.solve(R, reduced.B.T @ X), step, float(np.linalg.norm(residual) / scale)


def riccati_rows(sizes, qz_max: int, peers: bool) -> None:
    print(f"{'N':>5} {'states':>6} {'Schur s':>8} {'scipy QZ s':>10} {'QZ/Schur':>8} {'design s':>9} {'objective':>15}")
    for n in sizes:
        plant, reduced, Q_r, R = care_data(n)
        (X, _), schur = timed(lambda: _care_schur(reduced.A, reduced.B, Q_r, R))
        K_schur = np.linalg.solve(R, reduced.B.T @ X)
        if n <= qz_max:
            X_qz, qz = timed(lambda: scipy.linalg.solve_continuous_are(reduced.A, reduced.B, Q_r, R))
            qz_text, ratio = f"{qz:10.2f}", f"{qz / schur:7.1f}x"
            assert np.allclose(X_qz, X, rtol=1e-6, atol=1e-9 * np.abs(X).max()), "the two CAREs disagree"
        else:
            qz_text, ratio = f"{'-':>10}", f"{'-':>8}"
        design, total = timed(lambda: ring_h2(plant, WEIGHTS))
        print(f"{n:>5} {2 * n - 1:>6} {schur:8.2f} {qz_text} {ratio} {total:9.2f} {design.objective:15.9g}", flush=True)
        if peers:
            K0 = reduced.reduced_gain(embedded_gain(n, plant))
            (K_nk, steps), nk = timed(lambda: newton_kleinman(reduced, Q_r, R, K0))
            (K_sign, sign_steps, residual), sign = timed(lambda: sign_care(reduced, Q_r, R))
            scale = np.abs(K_schur).max()
            print(f"      Newton-Kleinman from the N/2 ring's gain {nk:.2f} s ({steps} steps, gain off by "
                  f"{np.abs(K_nk - K_schur).max() / scale:.1e}); sign function {sign:.2f} s ({sign_steps} steps, "
                  f"residual {residual:.1e}, gain off by {np.abs(K_sign - K_schur).max() / scale:.1e})", flush=True)


def sdp_row(n: int) -> None:
    plant = ring(n).plant
    lqr, riccati = timed(lambda: ring_h2(plant, WEIGHTS))
    sdp, seconds = timed(lambda: ring_h2(plant, WEIGHTS, method="sdp"))
    print(f"SDP N = {n} ({sdp.solver}) {seconds:.2f} s, reduced Riccati {riccati:.3f} s, ratio {seconds / riccati:.0f}x; "
          f"SDP optimum {sdp.sdp_objective:.6f} (mixed-traffic {PUBLISHED_UNIFORM[n]:.6f}), relative lift over "
          f"the Riccati optimum {sdp.sdp_objective / lqr.objective - 1:.1e}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--big", action="store_true", help="add N = 400 .. 1000 (minutes)")
    parser.add_argument("--sizes", type=int, nargs="+", help="these N instead (overrides --big)")
    parser.add_argument("--qz-max", type=int, default=300, help="largest N for scipy's QZ route (default 300)")
    parser.add_argument("--peers", action="store_true", help="add Newton-Kleinman and the matrix sign function")
    parser.add_argument("--threads", type=int, default=1, help="BLAS threads (default 1)")
    parser.add_argument("--smoke", action="store_true", help="a tiny size for the smoke test: N = 20, the N = 8 SDP")
    args = parser.parse_args()
    sizes = (20,) if args.smoke else tuple(args.sizes or (50, 100, 200) + ((400, 600, 800, 1000) if args.big else ()))
    with threadpool_limits(args.threads):
        print(f"ring H2 designs: OVM alpha 0.6, beta 0.9, s* = 20 m, two CAVs N/2 apart, weights (0.01, 0.05, 0.1), "
              f"BLAS threads {args.threads}")
        riccati_rows(sizes, args.qz_max, args.peers)
        sdp_row(8 if args.smoke else 40)


if __name__ == "__main__":
    main()
