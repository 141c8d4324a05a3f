#!/usr/bin/env python3
"""How fast an agglomerate's shape alone would make it turn in the shear flow.

The free-draining rigid body: every particle feels Stokes drag in proportion
to its velocity relative to the undisturbed shear u = S y e_x (docs/methods.md §4,
S = 0.5), the fluid is not disturbed by the particles, there is no inertia,
and the agglomerate does not deform. Zero net torque about the centroid then
fixes the angular velocity at every instant,

    J Ω = S (0, Σ y z, −Σ y²),   J = Σ (|r|² I − r rᵀ),

which for a body spread isotropically gives Ω = −S/2 e_z (the fluid
element's rate) and for one elongated in the x–y plane (second moments
a² > b²) a rate that swings between 2b²/(a²+b²) and 2a²/(a²+b²) of S/2 and
averages 2ab/(a²+b²) over a turn (the Jeffery-like limit of a rigid
porous body). Integrating it from an agglomerate's orientation at t = 0
gives the rotation its shape alone predicts; set beside the run's own
rotation, the difference is what inertia, the two-way coupling and
restructuring add.

Usage:
    python3 scripts/shape_rotation.py RUN.h5 [RUN.h5 ...]      # a run's t = 0 snapshot against its snapshots
    python3 scripts/shape_rotation.py data/agglomerates/G1.h5  # a file, principal axes along x, y, z (longest along x)
    python3 scripts/shape_rotation.py --self-test              # the closed forms below

Both rates are the mean in-plane angular rate of the particles about the
centroid (angles unwrapped between outputs; the same quantity as the
labelled-particle rotation of postproc, as a mean rate), in units of S/2.
"""
import argparse
import sys

import h5py
import numpy as np

S = 0.5


def free_draining_omega(r):
    """Angular velocity of the free-draining rigid body with positions r about its centroid."""
    j = (r ** 2).sum() * np.eye(3) - r.T @ r
    torque = np.array([0.0, S * (r[:, 1] * r[:, 2]).sum(), -S * (r[:, 1] ** 2).sum()])
    return np.linalg.solve(j, torque)


def rotation_matrix(w, h):
    """Rotation by the angle |w| h about w (Rodrigues)."""
    th = np.linalg.norm(w) * h
    if th == 0.0:
        return np.eye(3)
    k = w / np.linalg.norm(w)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(th) * kx + (1.0 - np.cos(th)) * kx @ kx


def in_plane_angle(r):
    return np.arctan2(r[:, 1], r[:, 0])


def unwrap_step(prev, r):
    a = in_plane_angle(r)
    return a, (a - prev + np.pi) % (2.0 * np.pi) - np.pi


def mean_rate(total, r0, span):
    """The particles' mean in-plane rate from their unwrapped angles turned over `span`, in units of
    S/2, positive as the shear turns them (clockwise); particles on the axis left out."""
    return -total[off_axis(r0)].mean() / span / (S / 2.0)


def predicted_rate(r0, t_end, h=0.01):
    """Mean in-plane rotation rate (units of S/2, positive clockwise as the shear turns) over t_end."""
    r = r0 - r0.mean(0)
    ang = in_plane_angle(r)
    total = np.zeros(len(r))
    steps = int(round(t_end / h))
    for _ in range(steps):
        w = free_draining_omega(r)
        # midpoint rule: the rate at the half-turned orientation
        rm = r @ rotation_matrix(w, 0.5 * h).T
        r = r @ rotation_matrix(free_draining_omega(rm), h).T
        ang, d = unwrap_step(ang, r)
        total += d
    return mean_rate(total, r0, steps * h)


def off_axis(r0):
    """Particles whose in-plane angle is defined (not on the z axis through the centroid)."""
    r = r0 - r0.mean(0)
    rho = np.hypot(r[:, 0], r[:, 1])
    return rho > 1e-9 * max(rho.max(), 1e-300)


def in_plane_aspect(r):
    """sqrt of the ratio of the principal second moments of the x–y projection."""
    r = r - r.mean(0)
    ev = np.linalg.eigvalsh(r[:, :2].T @ r[:, :2])
    return float(np.sqrt(ev[1] / ev[0]))


def principal_frame(x):
    r = x - x.mean(0)
    ev, vec = np.linalg.eigh(r.T @ r)
    return r @ vec[:, ::-1]  # longest along x


def self_test():
    """The closed forms of the module docstring: an isotropic body turns at S/2, one elongated
    2:1 in the shear plane at 2ab/(a²+b²) of S/2 averaged over whole turns."""
    lattice = np.stack(np.meshgrid(*[np.arange(-3.0, 4.0)] * 3), -1).reshape(-1, 3)
    iso = predicted_rate(lattice, 10.0)
    assert abs(iso - 1.0) < 1e-12, f"isotropic lattice: {iso}, expected 1"
    long = lattice * np.array([2.0, 1.0, 1.0])
    a2, b2 = (long[:, 0] ** 2).mean(), (long[:, 1] ** 2).mean()
    closed = 2.0 * np.sqrt(a2 * b2) / (a2 + b2)
    turns = 10 * 2.0 * np.pi / (closed * S / 2.0)
    got = predicted_rate(long, turns, h=0.02)
    assert abs(got - closed) < 1e-5, f"2:1 body over 10 turns: {got}, closed form {closed}"
    print(f"self-test passed: isotropic {iso:.12f} (1), 2:1 over 10 turns {got:.7f} ({closed:.7f})")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="*", help="run files (snapshots/) or agglomerate files (particles/position)")
    ap.add_argument("--self-test", action="store_true", help="check the integration against the closed forms and exit")
    ap.add_argument("--t-end", type=float, default=30.0, help="time to integrate the free-draining body over (agglomerate files; a run uses its own span)")
    a = ap.parse_args()
    if a.self_test:
        self_test()
        return
    if not a.files:
        ap.error("give run or agglomerate files (or --self-test)")
    for path in a.files:
        try:
            f = h5py.File(path, "r")
        except OSError as e:
            sys.exit(f"{path}: cannot open as HDF5 ({e})")
        with f:
            if "snapshots" in f:
                snaps = f["snapshots"]
                keys = sorted(snaps.keys())
                if len(keys) < 2:
                    sys.exit(f"{path}: snapshots: expected at least 2, found {len(keys)}")
                first = snaps[keys[0]]
                r0 = first["position"][:]
                t0, t1 = float(first.attrs["time"]), float(snaps[keys[-1]].attrs["time"])
                ang = in_plane_angle(r0 - r0.mean(0))
                total = np.zeros(len(r0))
                for k in keys[1:]:
                    x = snaps[k]["position"][:]
                    ang, d = unwrap_step(ang, x - x.mean(0))
                    total += d
                observed = mean_rate(total, r0, t1 - t0)
                pred = predicted_rate(r0, t1 - t0)
                print(f"{path}: N = {len(r0)}, in-plane aspect at t = {t0:g}: {in_plane_aspect(r0):.2f}; "
                      f"rotation / (S/2) over t = {t0:g}–{t1:g}: free-draining rigid body {pred:.3f}, the run {observed:.3f}")
            elif "particles" in f and "position" in f["particles"]:
                r0 = principal_frame(f["particles/position"][:])
                pred = predicted_rate(r0, a.t_end)
                print(f"{path}: N = {len(r0)}, principal axes along x, y, z, in-plane aspect {in_plane_aspect(r0):.2f}; "
                      f"free-draining rigid body over t = 0–{a.t_end:g}: rotation / (S/2) = {pred:.3f}")
            else:
                sys.exit(f"{path}: expected a run file (snapshots/) or an agglomerate file (particles/position), found neither")


if __name__ == "__main__":
    main()
