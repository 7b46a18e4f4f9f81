#!/usr/bin/python3
"""Independent reader and checker of the VTU/PVD output of an mcafrac run directory.

Checks, using the standard library only (xml.etree, struct):
  - elements.pvd and pairs.pvd are valid XML, list existing files, with strictly increasing
    timesteps (the first at t = 0);
  - every .vtu parses, is an UnstructuredGrid with raw appended data, little-endian and UInt64
    block headers, and every DataArray's block (read at its offset) holds exactly
    NumberOfPoints (PointData, Points) or NumberOfCells (CellData) x components x type-size bytes;
    the blocks tile the appended section exactly;
  - Points have three components and z = 0;
  - cells are consistent: element files have one vertex cell (type 1) per point with
    connectivity 0..n-1; pair files have line cells (type 3) of 2 ids each, all < NumberOfPoints;
    offsets are 1, 2, ... (vertices) or 2, 4, ... (lines);
  - the element "displacement" equals Points minus the Points of frame 0 to 1e-12 m (z = 0),
    and frame 0 has zero displacement.

  - the last frame has moved (non-zero displacement) and, with --frames N, each .pvd lists N
    frames.

Usage: check_vtu.py RUN_DIR [--frames N]   (exit 0 when every check passes, 1 otherwise)
"""

import math
import os
import struct
import sys
import xml.etree.ElementTree as ET

TYPE_SIZE = {
    "Int8": 1, "UInt8": 1, "Int16": 2, "UInt16": 2, "Int32": 4, "UInt32": 4,
    "Int64": 8, "UInt64": 8, "Float32": 4, "Float64": 8,
}
TYPE_FMT = {
    "Int8": "b", "UInt8": "B", "Int16": "h", "UInt16": "H", "Int32": "i", "UInt32": "I",
    "Int64": "q", "UInt64": "Q", "Float32": "f", "Float64": "d",
}
# Absolute tolerance on displacement vs Points - Points(frame 0): positions are ~0.1 m, so the
# difference of two doubles has a rounding error of ~1e-17 m; 1e-12 m is far below any physical
# displacement of the run (~1e-6 m) yet far above round-off.
DISP_TOL = 1e-12

failures = []


def fail(msg):
    failures.append(msg)
    print("FAIL: " + msg)


def read_vtu(path):
    """Returns (n_points, n_cells, {section: {name: (type, comps, values)}})."""
    with open(path, "rb") as f:
        raw = f.read()
    marker = raw.find(b"<AppendedData")
    if marker < 0:
        raise ValueError("no AppendedData section")
    start = raw.find(b"_", marker)
    if start < 0:
        raise ValueError("no '_' marker in AppendedData")
    data_start = start + 1
    end_tag = raw.rfind(b"</AppendedData>")
    if end_tag < data_start:
        raise ValueError("no closing </AppendedData>")
    # Parse the XML with the binary payload removed (it is not valid character data).
    xml_text = raw[:data_start] + raw[end_tag:]
    root = ET.fromstring(xml_text)
    if root.tag != "VTKFile" or root.get("type") != "UnstructuredGrid":
        raise ValueError("not a VTKFile of type UnstructuredGrid")
    if root.get("byte_order") != "LittleEndian":
        raise ValueError("byte_order is %r, expected LittleEndian" % root.get("byte_order"))
    if root.get("header_type") != "UInt64":
        raise ValueError("header_type is %r, expected UInt64" % root.get("header_type"))
    appended = root.find("AppendedData")
    if appended is None or appended.get("encoding") != "raw":
        raise ValueError("AppendedData encoding is not raw")
    pieces = root.findall("UnstructuredGrid/Piece")
    if len(pieces) != 1:
        raise ValueError("expected one Piece, found %d" % len(pieces))
    piece = pieces[0]
    n_points = int(piece.get("NumberOfPoints"))
    n_cells = int(piece.get("NumberOfCells"))

    sections = {}
    blocks = []  # (offset, total bytes incl. header)
    for sec in ("PointData", "CellData", "Points", "Cells"):
        node = piece.find(sec)
        if node is None:
            raise ValueError("missing <%s>" % sec)
        arrays = {}
        for da in node.findall("DataArray"):
            name = da.get("Name")
            typ = da.get("type")
            comps = int(da.get("NumberOfComponents", "1"))
            if da.get("format") != "appended":
                raise ValueError("%s/%s: format %r" % (sec, name, da.get("format")))
            if typ not in TYPE_SIZE:
                raise ValueError("%s/%s: unknown type %r" % (sec, name, typ))
            off = int(da.get("offset"))
            pos = data_start + off
            if pos + 8 > end_tag:
                raise ValueError("%s/%s: offset %d beyond the data" % (sec, name, off))
            (nbytes,) = struct.unpack_from("<Q", raw, pos)
            if pos + 8 + nbytes > end_tag:
                raise ValueError("%s/%s: block of %d bytes runs past the data" % (sec, name, nbytes))
            if sec in ("PointData", "Points"):
                count = n_points
            elif sec == "CellData":
                count = n_cells
            else:  # Cells: checked below from their meaning
                count = None
            if count is not None:
                expected = count * comps * TYPE_SIZE[typ]
                if nbytes != expected:
                    fail("%s: %s/%s holds %d bytes, expected %d x %d x %d = %d"
                         % (path, sec, name, nbytes, count, comps, TYPE_SIZE[typ], expected))
            if nbytes % TYPE_SIZE[typ] != 0:
                raise ValueError("%s/%s: %d bytes is not a multiple of %d"
                                 % (sec, name, nbytes, TYPE_SIZE[typ]))
            n_values = nbytes // TYPE_SIZE[typ]
            values = struct.unpack_from("<%d%s" % (n_values, TYPE_FMT[typ]), raw, pos + 8)
            arrays[name] = (typ, comps, values)
            blocks.append((off, 8 + nbytes))
        sections[sec] = arrays

    # The blocks tile the appended data: consecutive, no gap, no overlap, and after the last one
    # only whitespace up to </AppendedData>.
    blocks.sort()
    cursor = 0
    for off, size in blocks:
        if off != cursor:
            fail("%s: appended block at offset %d, expected %d" % (path, off, cursor))
        cursor = off + size
    tail = raw[data_start + cursor:end_tag]
    if tail.strip() != b"":
        fail("%s: %d unexpected bytes after the last block" % (path, len(tail.strip())))
    return n_points, n_cells, sections


def check_grid(path, n_points, n_cells, sections, kind):
    pts = sections["Points"].get("Points")
    if pts is None:
        fail("%s: no Points array" % path)
        return None
    typ, comps, values = pts
    if comps != 3 or typ not in ("Float32", "Float64"):
        fail("%s: Points are %s x %d, expected Float64 x 3" % (path, typ, comps))
    if len(values) != 3 * n_points:
        fail("%s: %d point values for %d points" % (path, len(values), n_points))
    bad_z = [k for k in range(n_points) if values[3 * k + 2] != 0.0]
    if bad_z:
        fail("%s: %d points with z != 0 (first id %d)" % (path, len(bad_z), bad_z[0]))
    if not all(math.isfinite(v) for v in values):
        fail("%s: non-finite point coordinates" % path)

    cells = sections["Cells"]
    for name in ("connectivity", "offsets", "types"):
        if name not in cells:
            fail("%s: Cells has no %s array" % (path, name))
            return values
    conn = cells["connectivity"][2]
    offs = cells["offsets"][2]
    types = cells["types"][2]
    if len(offs) != n_cells or len(types) != n_cells:
        fail("%s: %d offsets and %d types for %d cells" % (path, len(offs), len(types), n_cells))
    if kind == "elements":
        if n_cells != n_points:
            fail("%s: %d vertex cells for %d points" % (path, n_cells, n_points))
        if any(t != 1 for t in types):
            fail("%s: element cells are not all vertices (type 1)" % path)
        if list(conn) != list(range(n_points)):
            fail("%s: vertex connectivity is not 0..n-1" % path)
        if list(offs) != list(range(1, n_cells + 1)):
            fail("%s: vertex offsets are not 1..n" % path)
    else:
        if any(t != 3 for t in types):
            fail("%s: pair cells are not all lines (type 3)" % path)
        if len(conn) != 2 * n_cells:
            fail("%s: %d connectivity ids for %d lines" % (path, len(conn), n_cells))
        if list(offs) != [2 * (c + 1) for c in range(n_cells)]:
            fail("%s: line offsets are not 2, 4, ..." % path)
        bad = [v for v in conn if v < 0 or v >= n_points]
        if bad:
            fail("%s: %d line ids out of [0, %d) (e.g. %d)" % (path, len(bad), n_points, bad[0]))
        if any(conn[2 * c] == conn[2 * c + 1] for c in range(min(n_cells, len(conn) // 2))):
            fail("%s: a line joins a point to itself" % path)
    if n_points == 0 or n_cells == 0:
        fail("%s: empty grid (%d points, %d cells)" % (path, n_points, n_cells))
    return values


def read_pvd(pvd_path):
    root = ET.parse(pvd_path).getroot()
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        fail("%s: not a VTKFile Collection" % pvd_path)
        return []
    entries = []
    for ds in root.findall("Collection/DataSet"):
        entries.append((float(ds.get("timestep")), ds.get("file")))
    if not entries:
        fail("%s: no DataSet" % pvd_path)
    base = os.path.dirname(pvd_path)
    for k, (t, f) in enumerate(entries):
        if not os.path.isfile(os.path.join(base, f)):
            fail("%s: listed file %s does not exist" % (pvd_path, f))
        if k > 0 and not t > entries[k - 1][0]:
            fail("%s: timestep %g does not increase (previous %g)" % (pvd_path, t, entries[k - 1][0]))
    if entries and entries[0][0] != 0.0:
        fail("%s: first timestep is %g, expected 0" % (pvd_path, entries[0][0]))
    return [(t, os.path.join(base, f)) for t, f in entries]


def main():
    args = sys.argv[1:]
    want_frames = None
    if len(args) == 3 and args[1] == "--frames":
        want_frames = int(args[2])
    elif len(args) != 1:
        print(__doc__)
        return 2
    run_dir = args[0]
    expected_frames = None
    checked = 0
    for kind in ("elements", "pairs"):
        pvd = os.path.join(run_dir, kind + ".pvd")
        if not os.path.isfile(pvd):
            fail("%s does not exist" % pvd)
            continue
        entries = read_pvd(pvd)
        if expected_frames is None:
            expected_frames = len(entries)
        elif len(entries) != expected_frames:
            fail("%s lists %d frames, elements.pvd %d" % (pvd, len(entries), expected_frames))
        if want_frames is not None and len(entries) != want_frames:
            fail("%s lists %d frames, expected %d" % (pvd, len(entries), want_frames))
        ref_points = None
        n_ref = None
        moved = 0.0
        for t, path in entries:
            if not os.path.isfile(path):
                continue
            try:
                n_points, n_cells, sections = read_vtu(path)
            except (ValueError, ET.ParseError, struct.error) as e:
                fail("%s: %s" % (path, e))
                continue
            checked += 1
            points = check_grid(path, n_points, n_cells, sections, kind)
            if n_ref is None:
                n_ref = (n_points, n_cells)
            elif (n_points, n_cells) != n_ref:
                fail("%s: %d points / %d cells, frame 0 had %d / %d"
                     % (path, n_points, n_cells, n_ref[0], n_ref[1]))
            if kind != "elements" or points is None:
                continue
            disp = sections["PointData"].get("displacement")
            if disp is None or disp[1] != 3 or disp[0] != "Float64":
                fail("%s: no Float64 x 3 displacement array" % path)
                continue
            if ref_points is None:
                ref_points = points
            worst = 0.0
            for k in range(3 * n_points):
                expected = points[k] - ref_points[k]
                worst = max(worst, abs(disp[2][k] - expected))
            if worst > DISP_TOL:
                fail("%s: displacement differs from Points - Points(frame 0) by %.3g m"
                     % (path, worst))
            moved = max(abs(v) for v in disp[2])
            print("%s: t = %g s, %d points, %d cells, max |u| = %.3g m, mismatch %.2g m"
                  % (os.path.relpath(path, run_dir), t, n_points, n_cells, moved, worst))
            if t == 0.0 and moved != 0.0:
                fail("%s: frame 0 has a non-zero displacement %.3g m" % (path, moved))
        if kind == "elements" and not moved > 0.0:
            fail("%s: the last frame has not moved (max |u| = %g m)" % (pvd, moved))
    if expected_frames is not None and expected_frames < 2:
        fail("only %d frame(s): the displacement check needs at least 2" % expected_frames)
    if checked == 0:
        fail("no VTU file checked")
    if failures:
        print("%d failure(s)" % len(failures))
        return 1
    print("OK: %d VTU files checked" % checked)
    return 0


if __name__ == "__main__":
    sys.exit(main())
