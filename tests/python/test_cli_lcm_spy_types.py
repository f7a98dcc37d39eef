"""scripts/lcm_spy_types.sh: the Java classes of our LCM types, so lcm-spy decodes our channels.
lcm-spy matches a message to a class by its fingerprint, so the test loads each class from the
jar in a JVM and compares its fingerprint with the Python type's."""

import re
import shutil
import struct
import subprocess

import pytest

from conftest import REPO_ROOT

SCRIPT = REPO_ROOT / "scripts" / "lcm_spy_types.sh"

needs_jdk = pytest.mark.skipif(not (shutil.which("javac") and shutil.which("java") and shutil.which("jar")),
                                reason="no JDK (javac, jar): sudo apt-get install openjdk-17-jdk-headless")

PRINT_FINGERPRINTS = """
public class Fingerprints {
    public static void main(String[] names) throws Exception {
        for (String name : names) {
            System.out.println(name + " " + Class.forName("handoff_lcm." + name).getField("LCM_FINGERPRINT").getLong(null));
        }
    }
}
"""


def _lcm_jar():
    found = sorted(REPO_ROOT.glob(".venv/lib/python3*/site-packages/share/java/lcm.jar"))
    if not found:
        pytest.skip("lcm.jar not found (the LCM wheel in .venv)")
    return found[0]


@needs_jdk
def test_jar_holds_every_type_with_the_python_fingerprints(tmp_path):
    from handoff_tools.lcm_types import handoff_lcm

    jar = tmp_path / "types.jar"
    result = subprocess.run(["sh", str(SCRIPT), str(jar)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert f"wrote {jar}" in result.stdout and jar.is_file()

    declared = re.findall(r"^\s*struct\s+(\w+)", (REPO_ROOT / "runtime/messages/handoff_lcm.lcm").read_text(), re.M)
    listing = subprocess.run(["jar", "tf", str(jar)], capture_output=True, text=True, check=True).stdout.split()
    assert declared and {f"handoff_lcm/{name}.class" for name in declared} <= set(listing)

    source = tmp_path / "Fingerprints.java"
    source.write_text(PRINT_FINGERPRINTS)
    out = subprocess.run(["java", "-cp", f"{jar}:{_lcm_jar()}", str(source), *declared], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    java = dict(line.split() for line in out.stdout.splitlines())
    types = handoff_lcm()
    for name in declared:
        python = struct.unpack(">q", getattr(types, name)._get_packed_fingerprint())[0]
        assert int(java[name]) == python, name


def test_script_says_what_to_install_without_a_jdk(tmp_path):
    """With no javac on PATH it names the Debian package instead of failing obscurely."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool in ("sh", "dirname", "mktemp", "rm", "find", "mkdir", "cat"):
        if shutil.which(tool):
            (bin_dir / tool).symlink_to(shutil.which(tool))
    result = subprocess.run([shutil.which("sh"), str(SCRIPT), str(tmp_path / "t.jar")], capture_output=True,
                            text=True, env={"PATH": str(bin_dir)}, timeout=60)
    assert result.returncode == 2 and "openjdk-17-jdk-headless" in result.stderr
