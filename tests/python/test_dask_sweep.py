"""examples/dask_sweep.py on a dask LocalCluster with 2 workers: the merged shards are the same
envelope CSV, byte for byte, as one unsharded `vbi sweep`; a failing shard reports vbi's error."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "examples" / "dask_sweep.py"


def bridge_file(tmp_path):
    p = tmp_path / "b15.json"
    p.write_text('{"name": "L15", "L": 15, "m": 20000, "f1": 6, "zeta": 0.0135}')
    return p


def test_dask_shards_merge_to_the_unsharded_envelope(vbi_bin, tmp_path):
    b = bridge_file(tmp_path)
    sweep = ["--train", "hslm-a1..a4", "--speeds", "140:420:5", "--bridge-file", str(b)]
    single = tmp_path / "single.csv"
    subprocess.run([str(vbi_bin), "sweep", *sweep, "--out", str(single)], check=True,
                   capture_output=True)
    merged = tmp_path / "merged.csv"
    shards = tmp_path / "shards"
    r = subprocess.run([sys.executable, str(SCRIPT), "--workers", "2", "--shards", "5",
                        "--vbi", str(vbi_bin), "--keep", str(shards), "--out", str(merged),
                        "--", *sweep], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "HSLM-A4" in r.stdout  # the summary of the merged sweep
    assert len(list(shards.glob("shard_*_of_5.jsonl"))) == 5
    assert merged.read_bytes() == single.read_bytes()
    assert single.read_text().count("\n") == 1 + 4 * 57


def test_a_failing_shard_reports_the_error(vbi_bin, tmp_path):
    r = subprocess.run([sys.executable, str(SCRIPT), "--workers", "1", "--shards", "2",
                        "--vbi", str(vbi_bin), "--", "--train", "hslm-a1",
                        "--speeds", "420:140:5"], capture_output=True, text=True, timeout=600)
    assert r.returncode != 0
    assert "--speeds" in r.stderr and "empty" in r.stderr
