"""The yardstick of bench_scale: numpy's FFT integration (Frankot-Chellappa) of a normal image.

    python3 frankot_chellappa.py NORMALS.npy HEIGHTS.npy

NORMALS.npy holds float32 unit normals, shape (rows, cols, 3), as basrelief reads them (y up).
Writes the integrated heights (float32, rows x cols). bench_scale times this whole process, as it
times basrelief's, so that the machine's speed cancels in the ratio of the two.
"""
import sys

import numpy as np


def integrate(normals):
    nz = np.maximum(normals[..., 2], 1e-3)
    p = -normals[..., 0] / nz  # dz/dx
    q = normals[..., 1] / nz  # dz/drow: y points up, rows down
    rows, cols = p.shape
    wx = np.fft.fftfreq(cols) * 2 * np.pi
    wy = np.fft.fftfreq(rows) * 2 * np.pi
    u, v = np.meshgrid(wx, wy)
    denom = u * u + v * v
    denom[0, 0] = 1.0
    z = (-1j * u * np.fft.fft2(p) - 1j * v * np.fft.fft2(q)) / denom
    z[0, 0] = 0.0
    return np.real(np.fft.ifft2(z)).astype(np.float32)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: frankot_chellappa.py NORMALS.npy HEIGHTS.npy")
    np.save(sys.argv[2], integrate(np.load(sys.argv[1])))
