"""Run by pvpython (tests/test_paraview.py): read an XDMF time series and a VTU file with
ParaView's own readers and write what ParaView sees as JSON.

    pvpython tests/paraview_read.py SERIES.xdmf FILE.vtu OUT.json
"""
import json
import sys

import numpy as np
from paraview import servermanager as sm
from paraview.simple import XDMFReader, XMLUnstructuredGridReader
from vtk.numpy_interface import dataset_adapter as dsa


def grab(source, t=None):
    """Points and point data of a reader's output (the first block of a composite) at time t."""
    source.UpdatePipeline(t) if t is not None else source.UpdatePipeline()
    d = dsa.WrapDataObject(sm.Fetch(source))
    if isinstance(d, dsa.CompositeDataSet):
        d = dsa.WrapDataObject(d.VTKObject.GetBlock(0))
    return {"points": np.asarray(d.Points).tolist(), **{k: np.asarray(d.PointData[k]).tolist()
                                                         for k in d.PointData.keys()}}


series = XDMFReader(FileNames=[sys.argv[1]])
times = [float(t) for t in series.TimestepValues]
vtu = XMLUnstructuredGridReader(FileName=[sys.argv[2]])
with open(sys.argv[3], "w") as f:
    json.dump({"times": times, "xdmf_last": grab(series, times[-1]), "vtu": grab(vtu)}, f)
