"""Open XDMF files with ParaView's XDMF 3 reader and print what it sees.

Usage: pvbatch scripts/check_xdmf.py FILE.xmf [FILE.xmf ...]
Exits non-zero if a file yields no points, or a point set yields no cells.
(`make paraview-check` installs ParaView from Debian and runs this on the demo output.)
"""
import sys
from paraview.simple import Xdmf3ReaderS

status = 0
for path in sys.argv[1:]:
    reader = Xdmf3ReaderS(FileName=[path])
    reader.UpdatePipeline()
    info = reader.GetDataInformation()
    npts, ncells = info.GetNumberOfPoints(), info.GetNumberOfCells()
    print(f"{path}: {npts} points, {ncells} cells, bounds {info.GetBounds()}")
    for name in reader.PointData.keys():
        arr = reader.PointData[name]
        print(f"    {name}: {arr.GetNumberOfComponents()} component(s), range {arr.GetRange()}")
    if npts == 0 or ncells == 0:
        print(f"{path}: ParaView sees no points or no cells", file=sys.stderr)
        status = 1
sys.exit(status)
