#!/usr/bin/env python3
"""Measures vision-aided ground speed (issue 14, item 2) on simulated bundles: the default replay's
GPS speed carried from pair to pair by the ratio of consecutive disparities,
    v_k = a * v_(k-1) * d_k / d_(k-1) + (1 - a) * gps_k      (frames equally spaced),
and the raw altitude that speed gives (altitude_raw * v_k / gps_k), against the truth.
a = 0 is today's GPS speed. Usage: scripts/vision-aided-speed.py BUNDLE_DIR...
(e.g. build/test-scratch/e2e_*/flight after ctest -R EndToEnd). Prints median/p95 errors in %."""
import csv
import os
import subprocess
import sys
import tempfile

CARRY = (0.0, 0.5, 0.8, 0.9, 0.95)
BIN = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'build', 'monoalt')


def rows(path):
    with open(path, newline='') as f:
        return list(csv.DictReader(f))


def quantile(v, q):
    v = sorted(v)
    return v[min(int(q * len(v)), len(v) - 1)] if v else float('nan')


def measure(alt, truth, a):
    speed_err, alt_err = [], []
    v_prev = d_prev = None
    for r, t in zip(alt, truth):
        if r['valid'] != '1':
            v_prev = None  # a withheld pair breaks the chain
            continue
        v_gps, d = float(r['speed_mps']), float(r['disparity_px'])
        v = v_gps if v_prev is None else a * v_prev * d / d_prev + (1.0 - a) * v_gps
        v_prev, d_prev = v, d
        v_true, h_true = float(t['speed_true_mps']), float(t['altitude_true_m'])
        speed_err.append(100.0 * abs(v - v_true) / v_true)
        alt_err.append(100.0 * abs(float(r['altitude_raw_m']) * v / v_gps - h_true) / h_true)
    return speed_err, alt_err


def main(bundles):
    print('%-24s %s' % ('bundle', '  '.join('a=%-4g speed / altitude med,p95' % a for a in CARRY)))
    with tempfile.TemporaryDirectory() as out:
        for b in bundles:
            subprocess.run([BIN, 'replay', b, '--out', out, '--quiet', '--no-plot'], check=True,
                           stdout=subprocess.DEVNULL)
            alt, truth = rows(os.path.join(out, 'altitude.csv')), rows(os.path.join(b, 'truth.csv'))
            cells = []
            for a in CARRY:
                s, h = measure(alt, truth, a)
                cells.append('%.3f,%.3f / %.3f,%.3f' % (quantile(s, .5), quantile(s, .95), quantile(h, .5),
                                                        quantile(h, .95)))
            print('%-24s %s' % (os.path.basename(os.path.dirname(os.path.abspath(b))), '  '.join(cells)))


if __name__ == '__main__':
    main(sys.argv[1:])
