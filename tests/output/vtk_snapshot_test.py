#!/usr/bin/python3
"""ParaView snapshots read back with VTK's own reader (Debian's python3-vtk9).

Runs `crushd run` on a scene with outputs.snapshotInterval, then opens series.pvd and every
.vtp it names with vtkXMLPolyDataReader and checks the counts against the run's own tables:
one id per grain present, the polygon count of each grain's hull, the cell arrays with their
components, volumes equal to the fragment table's, total volume conserved by the splits, and a
line with a positive normal force per contact.

usage: vtk_snapshot_test.py CRUSHD WORK_DIR
"""
import csv
import os
import shutil
import subprocess
import sys
import unittest
import xml.etree.ElementTree as ElementTree

from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

SCENE = """{
  "grains": {"count": 3, "radius": 0.025},
  "fracture": {"minDiameter": 0.0002},
  "container": {"cylinderRadius": 0.06},
  "preparation": {"deposit": true, "kineticEnergyThreshold": 1e-3, "maxTime": 0.3},
  "loading": {"displacementRate": 0.05, "stop": {"strain": 0.3}},
  "outputs": {"seriesInterval": 0.005, "snapshotInterval": 0.05, "fragmentTable": true}
}"""
INTERVAL = 0.05  # s, as in SCENE


def values(array):
    """The tuples of a VTK data array as Python values (a number or a tuple)."""
    if array.GetNumberOfComponents() == 1:
        return [array.GetTuple1(i) for i in range(array.GetNumberOfTuples())]
    return [array.GetTuple(i) for i in range(array.GetNumberOfTuples())]


def read(path):
    reader = vtkXMLPolyDataReader()
    reader.SetFileName(path)
    reader.Update()
    if reader.GetErrorCode() != 0:
        raise AssertionError(f"VTK could not read {path}")
    return reader.GetOutput()


class VtkSnapshotTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        crushd, work = sys.argv[1], sys.argv[2]
        shutil.rmtree(work, ignore_errors=True)
        os.makedirs(work)
        scene = os.path.join(work, "scene.json")
        with open(scene, "w") as f:
            f.write(SCENE)
        cls.out = os.path.join(work, "out")
        subprocess.run([crushd, "run", scene, "--out", cls.out, "--no-plots", "--no-progress"],
                       check=True, timeout=300, stdout=subprocess.DEVNULL)
        cls.snapshots = os.path.join(cls.out, "snapshots")
        with open(os.path.join(cls.out, "fragments.csv")) as f:
            cls.fragments = {int(row["id"]): row for row in csv.DictReader(f)}

    def datasets(self):
        root = ElementTree.parse(os.path.join(self.snapshots, "series.pvd")).getroot()
        self.assertEqual(root.get("type"), "Collection")
        return [(float(d.get("timestep")), int(d.get("part")), d.get("file"))
                for d in root.iter("DataSet")]

    def test_the_series_names_two_parts_per_snapshot_at_the_interval(self):
        datasets = self.datasets()
        self.assertGreaterEqual(len(datasets), 2 * 8)
        times = [t for t, part, _ in datasets if part == 0]
        self.assertEqual(len(times), len(datasets) // 2)
        for k, (before, after) in enumerate(zip(times, times[1:])):
            self.assertGreater(after, before)
            self.assertGreaterEqual(after, (k + 1) * INTERVAL - 1e-12)
        for _, _, name in datasets:
            self.assertTrue(os.path.isfile(os.path.join(self.snapshots, name)), name)

    def test_grains_are_polygons_with_their_cell_data(self):
        initial_volume = None
        broken = False
        for time, part, name in self.datasets():
            if part != 0:
                continue
            grains = read(os.path.join(self.snapshots, name))
            cells = grains.GetNumberOfCells()
            self.assertEqual(grains.GetNumberOfPolys(), cells, name)
            self.assertEqual(grains.GetNumberOfLines(), 0)
            data = grains.GetCellData()
            arrays = {data.GetArrayName(i): data.GetArray(i) for i in range(data.GetNumberOfArrays())}
            self.assertEqual(set(arrays), {"id", "generation", "diameter", "volume", "velocity",
                                           "principal_stresses"})
            for array_name, components in [("id", 1), ("generation", 1), ("diameter", 1),
                                           ("volume", 1), ("velocity", 3),
                                           ("principal_stresses", 3)]:
                self.assertEqual(arrays[array_name].GetNumberOfComponents(), components)
                self.assertEqual(arrays[array_name].GetNumberOfTuples(), cells)
            ids = [int(v) for v in values(arrays["id"])]
            volume = values(arrays["volume"])
            generation = [int(v) for v in values(arrays["generation"])]
            for s1, s2, s3 in values(arrays["principal_stresses"]):
                self.assertTrue(s1 >= s2 >= s3)
            total = 0.0
            for grain in sorted(set(ids)):
                faces = [i for i in range(cells) if ids[i] == grain]
                record = self.fragments[grain]
                # every face of a grain carries the grain's values, the fragment table's
                self.assertEqual(len({volume[i] for i in faces}), 1)
                self.assertAlmostEqual(volume[faces[0]], float(record["volume_m3"]),
                                       delta=1e-9 * float(record["volume_m3"]))
                self.assertEqual(generation[faces[0]], int(record["generation"]))
                self.assertGreaterEqual(len(faces), 4, "a closed hull has at least 4 faces")
                total += volume[faces[0]]
                broken = broken or generation[faces[0]] > 0
            for cell in range(cells):
                self.assertGreaterEqual(grains.GetCell(cell).GetNumberOfPoints(), 3)
            if initial_volume is None:
                initial_volume = total
                self.assertEqual(len(set(ids)), 3, "the three grains at the start")
            # splits conserve volume, and no piece fell below the size cut-off
            self.assertAlmostEqual(total, initial_volume, delta=1e-9 * initial_volume)
        self.assertTrue(broken, "some grain broke during the run")

    def test_contacts_are_lines_with_a_positive_normal_force(self):
        lines_seen = 0
        for _, part, name in self.datasets():
            if part != 1:
                continue
            contacts = read(os.path.join(self.snapshots, name))
            lines = contacts.GetNumberOfLines()
            self.assertEqual(contacts.GetNumberOfCells(), lines)
            self.assertEqual(contacts.GetNumberOfPoints(), 2 * lines)
            force = contacts.GetCellData().GetArray("normal_force")
            self.assertIsNotNone(force, name)
            self.assertEqual(force.GetNumberOfTuples(), lines)
            if lines:
                self.assertTrue(all(f > 0 for f in values(force)))
            lines_seen += lines
        self.assertGreater(lines_seen, 0)


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0], "-v"])
