# What ParaView 5.11 reads from the Writer's sequences (tools/check_viewers.sh): run as
#   pvpython tools/viewers/paraview_check.py FOLDER [FOLDER ...]
# For each kind of file it opens the numbered series (from the first folder that has one) as File > Open
# does and prints one PV_RESULT line:
# the reader, the series' time values (seconds for .vtp, which carry the frame time; indices for the
# others), the points and cells of the second step, and the point arrays it holds.
import glob
import sys
import traceback

from paraview.simple import OpenDataFile

PATTERNS = ["particles.*.vtp", "particles.*.ply", "surface.*.ply", "surface.*.obj", "density.*.vdb", "endless.*.h5"]


def point_arrays(data):
    point_data = data.GetPointData()
    arrays = []
    for i in range(point_data.GetNumberOfArrays()):
        a = point_data.GetAbstractArray(i)
        arrays.append("%s(%s x%d)" % (a.GetName(), a.GetDataTypeAsString(), a.GetNumberOfComponents()))
    return arrays


def check(files):
    try:
        reader = OpenDataFile(files)
    except RuntimeError as e:
        if "requires 1 values" not in str(e):
            raise
        # A reader that takes one file (OBJ): not a series; open the first.
        result = check(files[:1])
        return dict(result, series="no: opens one file at a time") if isinstance(result, dict) else result
    if reader is None:
        return "no reader found for " + files[0].rsplit("/", 1)[-1]
    reader.UpdatePipelineInformation()
    values = reader.TimestepValues if hasattr(reader, "TimestepValues") else []
    times = [float(t) for t in values] if hasattr(values, "__len__") else [float(values)]
    algorithm = reader.GetClientSideObject()
    if len(times) > 1:
        algorithm.UpdateTimeStep(times[1])
    else:
        algorithm.Update()
    data = algorithm.GetOutputDataObject(0)
    return dict(reader=reader.GetXMLName(), files=len(files), times=[round(t, 6) for t in times],
                points=data.GetNumberOfPoints(), cells=data.GetNumberOfCells(), point_arrays=point_arrays(data))


def main():
    for pattern in PATTERNS:
        found = (sorted(glob.glob(folder + "/" + pattern)) for folder in sys.argv[1:])
        files = next((f for f in found if f), [])
        if not files:
            print("PV_RESULT", pattern, "no files")
            continue
        try:
            result = check(files)
        except Exception:
            result = "fails: " + traceback.format_exc().strip().splitlines()[-1][:120]
        print("PV_RESULT", pattern, result)


main()
