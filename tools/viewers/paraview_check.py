import sys, glob, traceback
from paraview.simple import *
out = sys.argv[1]
res = {}
for pattern in ["surface.*.ply", "surface.*.obj", "particles.*.ply", "density.*.vdb"]:
    files = sorted(glob.glob(out + "/" + pattern))
    try:
        r = OpenDataFile(files)
        r.UpdatePipelineInformation()
        ts = list(r.TimestepValues) if hasattr(r, "TimestepValues") else []
        r.UpdatePipeline(ts[1] if len(ts) > 1 else 0)
        di = r.GetDataInformation()
        res[pattern] = dict(reader=r.GetXMLName(), timesteps=len(ts), points=di.GetNumberOfPoints(), cells=di.GetNumberOfCells())
    except Exception as e:
        try:
            r = OpenDataFile(files[1])
            r.UpdatePipeline()
            di = r.GetDataInformation()
            res[pattern] = dict(series="no: " + str(e)[:60], reader=r.GetXMLName() if r else None, points=di.GetNumberOfPoints(), cells=di.GetNumberOfCells())
        except Exception as e2:
            res[pattern] = "fails: %s / %s" % (str(e)[:80], str(e2)[:80])
for k, v in res.items(): print("PV_RESULT", k, v)
