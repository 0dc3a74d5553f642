"""Open a porekit grid export (.vti) with VTK's own reader and check its grid and fields.

    check_vti.py FILE.vti --dims NX,NY,NZ --spacing M --origin X,Y,Z --fields a,b,...

Exit 0 when the cell counts, spacing, origin and cell-array names are as given.
"""
import argparse
import sys

import vtk


def main():
    p = argparse.ArgumentParser()
    p.add_argument("file")
    p.add_argument("--dims", required=True)
    p.add_argument("--spacing", type=float, required=True)
    p.add_argument("--origin", required=True)
    p.add_argument("--fields", required=True)
    a = p.parse_args()
    r = vtk.vtkXMLImageDataReader()
    r.SetFileName(a.file)
    r.Update()
    g = r.GetOutput()
    cells = [n - 1 for n in g.GetDimensions()]
    want = [int(x) for x in a.dims.split(",")]
    errors = []
    if cells != want:
        errors.append(f"cells per axis {cells}, expected {want}")
    if any(abs(s - a.spacing) > 1e-6 * a.spacing for s in g.GetSpacing()):
        errors.append(f"spacing {g.GetSpacing()}, expected {a.spacing}")
    origin = [float(x) for x in a.origin.split(",")]
    if any(abs(o - w) > 1e-6 * a.spacing for o, w in zip(g.GetOrigin(), origin)):
        errors.append(f"origin {g.GetOrigin()}, expected {origin}")
    cd = g.GetCellData()
    names = [cd.GetArrayName(i) for i in range(cd.GetNumberOfArrays())]
    if names != a.fields.split(","):
        errors.append(f"cell arrays {names}, expected {a.fields}")
    if g.GetNumberOfCells() != cd.GetArray(0).GetNumberOfTuples():
        errors.append("cell arrays do not have one value per cell")
    for e in errors:
        print(f"{a.file}: {e}", file=sys.stderr)
    sys.exit(1 if errors else 0)


if __name__ == "__main__":
    main()
