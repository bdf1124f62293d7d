"""Read slrkpm's VTK recording with VTK's own readers, as ParaView does, and compare it with
the full-precision MCAP recording of the same run.

Usage: check_vtk.py DIR/<scenario>.pvd RUN/particles.mcap

Every `.vtu` of the `.pvd` collection is read with `vtkXMLUnstructuredGridReader` (PyPI `vtk`):
one vertex cell per point and the documented point arrays; each file's points, velocity,
`eps_p`, `von_mises`, `pressure`, `temperature`, `plastic_strain_rate` and `damage` must
equal, bit for bit, the `/bodies/<body>/state` frame of the MCAP file at the same step (read with the PyPI `mcap` + `mcap-ros2-support` decoder),
its body index that frame's, and the `.pvd` times and the files' `TimeValue` the frames'
recorded times.
"""

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader


def mcap_frames(path):
    """{body index: [state frame, ...]} in recorded order."""
    frames = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        topics = [c.topic for c in summary.channels.values() if c.topic.endswith("/state")]
        for _, _, _, msg in reader.iter_decoded_messages(topics=topics):
            frames.setdefault(msg.body, []).append(msg)
    return frames


def main(pvd_path, mcap_path):
    pvd = Path(pvd_path)
    frames = mcap_frames(mcap_path)
    datasets = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    seen = {}
    for d in datasets:
        part = int(d.get("part"))
        k = seen.get(part, 0)
        seen[part] = k + 1
        name = d.get("file")
        frame = frames[part][k]
        reader = vtkXMLUnstructuredGridReader()
        reader.SetFileName(str(pvd.parent / name))
        reader.Update()
        grid = reader.GetOutput()
        n = grid.GetNumberOfPoints()

        def check(what, got, want):
            if not np.array_equal(got, want):
                sys.exit(f"{name}: {what} differs from the MCAP frame {k} of body {part}")

        check("point count", n, len(frame.eps_p))
        check("cell count", grid.GetNumberOfCells(), n)
        check("cell types", vtk_to_numpy(grid.GetCellTypes()), np.ones(n, dtype=np.uint8))
        check(".pvd timestep", float(d.get("timestep")), frame.time)
        check("TimeValue", vtk_to_numpy(grid.GetFieldData().GetArray("TimeValue")), [frame.time])
        check("points", vtk_to_numpy(grid.GetPoints().GetData()),
              np.asarray(frame.position).reshape(-1, 3))
        data = grid.GetPointData()
        array = lambda a: vtk_to_numpy(data.GetArray(a))
        check("velocity", array("velocity"), np.asarray(frame.velocity).reshape(-1, 3))
        for a in ("eps_p", "von_mises", "pressure", "temperature", "plastic_strain_rate", "damage"):
            check(a, array(a), np.asarray(getattr(frame, a)))
        check("body", array("body"), np.full(n, frame.body))
    for part, count in seen.items():
        if count != len(frames[part]):
            sys.exit(f"body {part}: {count} VTK files, {len(frames[part])} MCAP frames")
    if set(seen) != set(frames):
        sys.exit(f"bodies in the .pvd {sorted(seen)}, in the MCAP file {sorted(frames)}")
    print(f"vtk: {len(datasets)} files read by VTK's vtkXMLUnstructuredGridReader, "
          f"equal to the MCAP frames of {len(seen)} bodies")


if __name__ == "__main__":
    main(*sys.argv[1:])
