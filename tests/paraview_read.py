# What ParaView reads from Spillway's files, for tests/test_paraview.cpp: run as
#   pvpython tests/paraview_read.py OUT.json LABEL=GLOB [LABEL=GLOB ...]
# Each GLOB's files are opened together, as File > Open does with a numbered series, and every time
# step is read headless. OUT.json gets, per label: the reader, the series' time values, and for each
# step the points (coordinates and their type) and every point array's type, components and values,
# as ParaView holds them (Python's float repr is exact, so the test compares bit for bit).
import glob
import json
import sys

from paraview.simple import OpenDataFile
from vtk.util.numpy_support import vtk_to_numpy


def step(reader, time):
    algorithm = reader.GetClientSideObject()  # the builtin session: the pipeline runs in this process
    if time is None:
        algorithm.Update()
    else:
        algorithm.UpdateTimeStep(time)
    data = algorithm.GetOutputDataObject(0)
    points = data.GetPoints()
    arrays = {}
    point_data = data.GetPointData()
    for i in range(point_data.GetNumberOfArrays()):
        a = point_data.GetAbstractArray(i)
        arrays[a.GetName()] = dict(type=a.GetDataTypeAsString(), components=a.GetNumberOfComponents(),
                                   values=vtk_to_numpy(a).ravel().tolist())
    return dict(time=time, points=data.GetNumberOfPoints(), cells=data.GetNumberOfCells(),
                points_type=points.GetData().GetDataTypeAsString() if points else None,
                xyz=vtk_to_numpy(points.GetData()).ravel().tolist() if points else [], arrays=arrays)


def read_series(pattern):
    files = sorted(glob.glob(pattern))
    if not files:
        raise SystemExit("no files match " + pattern)
    reader = OpenDataFile(files)
    if reader is None:
        raise SystemExit("ParaView has no reader for " + files[0])
    reader.UpdatePipelineInformation()
    values = reader.TimestepValues  # a number, not a list, for a single time
    times = [float(t) for t in values] if hasattr(values, "__len__") else [float(values)]
    steps = [step(reader, t) for t in times] if times else [step(reader, None)]
    return dict(reader=reader.GetXMLName(), files=len(files), times=times, steps=steps)


def main():
    out = {}
    for spec in sys.argv[2:]:
        label, pattern = spec.split("=", 1)
        out[label] = read_series(pattern)
    with open(sys.argv[1], "w") as f:
        json.dump(out, f)


main()
