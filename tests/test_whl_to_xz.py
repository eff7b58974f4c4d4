"""scripts/whl_to_xz.sh and the unpacking in scripts/device_prelude.sh: a wheel packed as an xz
tarball unpacks to the same files, byte for byte, as the wheel's own zip holds."""

import re
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_round_trips_through_the_xz_tarball(tmp_path):
    files = {"fake/__init__.py": b"X = 1\n", "fake/lib.so": bytes(range(256)) * 64,
             "fake-1.0.dist-info/METADATA": b"Name: fake\nVersion: 1.0\n",
             "fake-1.0.dist-info/RECORD": b""}
    whl = tmp_path / "fake-1.0-py3-none-any.whl"
    with zipfile.ZipFile(whl, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in files.items():
            z.writestr(name, data)
    subprocess.run(["bash", str(ROOT / "scripts/whl_to_xz.sh"), str(whl)], check=True, capture_output=True)
    assert not whl.exists()
    tarball = tmp_path / "fake-1.0.tar.xz"
    # the prelude's own unpacking line, run as it is there
    prelude = (ROOT / "scripts/device_prelude.sh").read_text()
    code = re.search(r"python3 -c '([^']+)' \"\$t\" /tmp/site", prelude).group(1)
    site = tmp_path / "site"
    site.mkdir()
    subprocess.run([sys.executable, "-c", code, str(tarball), str(site)], check=True)
    got = {p.relative_to(site).as_posix(): p.read_bytes() for p in site.rglob("*") if p.is_file()}
    assert got == files
    with tarfile.open(tarball) as t:
        assert all(m.uid == 0 and m.gid == 0 for m in t.getmembers())
