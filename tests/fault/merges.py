#!/usr/bin/env python3
"""Waits until every robot's results.json holds an accurate T12 for every other robot.

    merges.py GROUND_TRUTH_YAML BUDGET_S STATE_DIR:ROBOT [STATE_DIR:ROBOT ...]

A pair counts when the result is `merged` or `composed` and within 0.10 m / 0.5 deg of the
ground truth of `frame simulate` (the requirement of tests/test_daemon_swarm.cpp). Prints
one line a pair at the end and `ELAPSED <s>` (the seconds until every pair held); exit 0
when every pair held within BUDGET_S, 1 otherwise, 2 on bad arguments. A results.json
that cannot be read yet is waited for (the daemon writes it atomically once a second).
"""
import json
import math
import os
import re
import sys
import time

T_TOL_M = 0.10
R_TOL_DEG = 0.5


def read_ground_truth(path):
    """robot -> 4x4 T_world_robot, from the rows under each robot's `T_world_robot:`."""
    out, robot, rows = {}, None, None
    with open(path) as f:
        for line in f:
            m = re.match(r"^  ([A-Za-z0-9_-]+):\s*$", line)
            if m:
                robot, rows = m.group(1), None
                continue
            if robot and line.strip() == "T_world_robot:":
                rows = []
                continue
            if rows is not None:
                m = re.match(r"^\s*-\s*\[(.*)\]\s*$", line)
                if not m:
                    rows = None
                    continue
                rows.append([float(x) for x in m.group(1).split(",")])
                if len(rows) == 4:
                    out[robot] = rows
                    rows = None
    return out


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def inverse_rigid(t):
    r = [[t[j][i] for j in range(3)] for i in range(3)]
    p = [-sum(r[i][k] * t[k][3] for k in range(3)) for i in range(3)]
    return [r[0] + [p[0]], r[1] + [p[1]], r[2] + [p[2]], [0.0, 0.0, 0.0, 1.0]]


def errors(gt, t):
    # t: T_own_peer as results.json holds it, 4x4 row-major (daemon/transform_json.hpp).
    d = matmul(inverse_rigid(gt), t)
    te = math.sqrt(sum(d[i][3] ** 2 for i in range(3)))
    c = max(-1.0, min(1.0, (d[0][0] + d[1][1] + d[2][2] - 1.0) / 2.0))
    return te, math.degrees(math.acos(c))


def read_results(state_dir):
    try:
        with open(os.path.join(state_dir, "results.json")) as f:
            return json.load(f).get("results", [])
    except (OSError, ValueError):
        return []


def check(gt, robots):
    """(all pairs ok, lines)."""
    ok, lines = True, []
    for state_dir, robot in robots:
        results = {r.get("peer_id"): r for r in read_results(state_dir)
                   if r.get("status") in ("merged", "composed")}
        for _, peer in robots:
            if peer == robot:
                continue
            r = results.get(peer)
            if r is None or len(r.get("T_own_peer", [])) != 4:
                ok = False
                lines.append(f"{robot} <- {peer}: none")
                continue
            te, re_ = errors(matmul(inverse_rigid(gt[robot]), gt[peer]), r["T_own_peer"])
            good = te <= T_TOL_M and re_ <= R_TOL_DEG
            ok = ok and good
            lines.append(f"{robot} <- {peer}: {r['status']} t_err {te:.3f} m r_err {re_:.3f} deg"
                         + ("" if good else " (OFF)"))
    return ok, lines


def main(argv):
    if len(argv) < 4:
        print(__doc__, file=sys.stderr)
        return 2
    gt = read_ground_truth(argv[1])
    budget = float(argv[2])
    robots = []
    for a in argv[3:]:
        state_dir, _, robot = a.rpartition(":")
        if not state_dir or robot not in gt:
            print(f"merges.py: bad STATE_DIR:ROBOT {a!r} (robot not in {argv[1]})", file=sys.stderr)
            return 2
        robots.append((state_dir, robot))
    t0 = time.monotonic()
    while True:
        ok, lines = check(gt, robots)
        if ok or time.monotonic() - t0 > budget:
            break
        time.sleep(0.25)
    for line in lines:
        print(line)
    print(f"ELAPSED {time.monotonic() - t0:.1f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
