#!/usr/bin/env python3
"""A perception process for ``basepush-sim --no-object-state``: it reads the
simulator's truth, adds its own seeded Gaussian noise and publishes the box's
ObjectState (and with ``--robot`` the robot's RobotState) for ``basepushd``.

It stands where an AprilTag detector or a motion-capture client would: replace
``truth`` by your own measurement and keep the rest.

* ``--mode lockstep``: one sample per simulator tick, stamped with the truth's stamp
  (the simulated clock is the daemon's clock in lockstep); the simulator waits for it
  before it lets the controller run the tick (``--perception-wait``).
* ``--mode realtime``: samples at ``--rate`` Hz (default 30) from the newest truth,
  stamped with ``CLOCK_MONOTONIC`` now, the daemon's clock in realtime.

``--bad KIND@N`` (repeatable) replaces the N-th box sample (from 1) by a bad one:
``nan``, ``inf``, ``range`` (x = 1e6 m), ``stale`` (stamped 1 s old) or ``future``
(stamped 1 s ahead); tests use it to check that the daemon rejects and counts them.
It prints ``ready`` on stderr once subscribed to the truth, and at the end
``published N bad M``.
"""

import argparse
import math
import random
import signal
import sys
import time

from basepush import ObjectSource, Perception, RobotSource, monotonic_ns

BAD_KINDS = ("nan", "inf", "range", "stale", "future")


def parse_bad(items):
    bad = {}
    for item in items:
        kind, _, n = item.partition("@")
        if kind not in BAD_KINDS or not n.isdigit() or int(n) < 1:
            raise SystemExit(f"--bad {item!r}: expected KIND@N, KIND one of {BAD_KINDS}, N >= 1")
        bad[int(n)] = kind
    return bad


def spoil(kind, pose, stamp_ns):
    """The bad version of one sample: (pose, stamp)."""
    x, y, th = pose
    if kind == "nan":
        return (math.nan, y, th), stamp_ns
    if kind == "inf":
        return (x, math.inf, th), stamp_ns
    if kind == "range":
        return (1e6, y, th), stamp_ns
    if kind == "stale":
        return pose, max(0, stamp_ns - 1_000_000_000)
    return pose, stamp_ns + 1_000_000_000


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--prefix", default="basepush")
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--rate", type=float, default=30.0, help="realtime publish rate, Hz")
    ap.add_argument("--noise-pos", type=float, default=0.002, help="position noise sigma, m")
    ap.add_argument("--noise-yaw", type=float, default=0.003, help="heading noise sigma, rad")
    ap.add_argument("--noise-vel", type=float, default=0.005,
                    help="velocity noise sigma, m/s and rad/s")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--robot", action="store_true", help="also publish the robot's state")
    ap.add_argument("--bad", action="append", default=[], metavar="KIND@N")
    ap.add_argument("--idle-exit", type=float, default=5.0,
                    help="exit after this many seconds without truth once truth was seen "
                         "(the simulator ended); before the first truth it waits")
    args = ap.parse_args()
    if not (math.isfinite(args.rate) and 0.1 <= args.rate <= 1000.0):
        raise SystemExit(f"--rate = {args.rate}: must be within [0.1, 1000] Hz")
    bad = parse_bad(args.bad)

    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    rng = random.Random(args.seed)
    p = Perception(args.prefix, strict=False)
    p.subscribe_truth()
    print("ready", file=sys.stderr, flush=True)
    published = n_bad = 0
    last_truth = time.monotonic()
    period = 1.0 / args.rate
    next_t = time.monotonic()

    def publish(truth, stamp_ns):
        nonlocal published, n_bad
        o = truth.object
        pose = (o.x + rng.gauss(0, args.noise_pos), o.y + rng.gauss(0, args.noise_pos),
                o.theta + rng.gauss(0, args.noise_yaw))
        tw = truth.object_twist
        nv = args.noise_vel
        twist = (tw.vx + rng.gauss(0, nv), tw.vy + rng.gauss(0, nv), tw.omega + rng.gauss(0, nv))
        kind = bad.get(published + 1)
        if kind:
            pose, stamp_ns = spoil(kind, pose, stamp_ns)
            n_bad += 1
        if args.robot:
            r = truth.robot
            p.publish_robot(r.x + rng.gauss(0, args.noise_pos), r.y + rng.gauss(0, args.noise_pos),
                            r.theta + rng.gauss(0, args.noise_yaw), v=truth.v, omega=truth.omega,
                            stamp_ns=stamp_ns, source=RobotSource.MOTION_CAPTURE)
        p.publish_object(*pose, vx=twist[0], vy=twist[1], omega=twist[2], stamp_ns=stamp_ns,
                         source=ObjectSource.VISION)
        published += 1

    latest = None
    while not stop:
        if args.mode == "lockstep":
            truths = p.truths()
            if truths:
                last_truth = time.monotonic()
                # Answer the newest tick only: older ones are already past.
                publish(truths[-1], truths[-1].stamp_ns)
            else:
                time.sleep(0.00005)
        else:
            t = p.truth()
            if t is not None:
                latest = t
                last_truth = time.monotonic()
            now = time.monotonic()
            if latest is not None and now >= next_t:
                publish(latest, monotonic_ns())
                next_t += period
                if next_t < now:
                    next_t = now + period
            time.sleep(min(0.001, max(0.0, next_t - time.monotonic())))
        if published and time.monotonic() - last_truth > args.idle_exit:
            break
    print(f"published {published} bad {n_bad}", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
