"""What pncw-cosim does not trust (docs/security.md): caches another user planted, crafted
archives, FMUs it did not build, a scheduler's address."""

from __future__ import annotations

import os
import shutil
import stat
import struct
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest
from fmi_host import ROOT, build

from pncw_cosim.fmu import archive as untrusted
from pncw_cosim.fmu import trust
from pncw_cosim.fmu.build import ForeignFmuWarning, built_hash, ensure_built, source_hash
from pncw_cosim.master import export_ssp, load_scenario
from pncw_cosim.master.scenario import FmuFileError, ScenarioError, check_fmu_file
from pncw_cosim.sweep import engine
from pncw_cosim.sweep.cases import worker_folder

ACTIVE = ROOT / "scenarios" / "active.toml"
OTHER_UID = 12345  # the user who plants files
needs_root = pytest.mark.skipif(
    os.geteuid() != 0, reason="planting a file as another user needs root (chown)"
)


@pytest.fixture
def tmpdir_here(tmp_path, monkeypatch):
    """The system's temporary folder moved into tmp_path, and no scratch folder made yet."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    monkeypatch.setattr(trust, "_SCRATCH", {})
    return folder


def _plant(path: Path, data: bytes) -> Path:
    """A file (and its folders) written as if by the user OTHER_UID."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    for owned in (path, *path.parents):
        os.chown(owned, OTHER_UID, OTHER_UID)
        if owned.name.startswith("pncw-cosim-"):
            break
    return path


def _tampered(data: bytes) -> bytes:
    """The same size, one byte changed (what a size check cannot see)."""
    return data[:-100] + bytes([data[-100] ^ 0xFF]) + data[-99:]


# -- caches another user planted ----------------------------------------------------------


@needs_root
def test_a_planted_fmu_in_the_sweep_worker_cache_is_never_used(tmpdir_here, fmus):
    real = fmus["CylinderTank"].read_bytes()
    planted = _plant(tmpdir_here / "pncw-cosim-sweep-abc123" / "CylinderTank.fmu", _tampered(real))
    dead = _plant(tmpdir_here / "pncw-cosim-sweep-999999999-x" / "CylinderTank.fmu", b"x")
    folder = worker_folder("abc123", {"CylinderTank": real}, ("s.toml", "text"))
    assert trust.privacy_problem(folder.parent) is None
    assert stat.S_IMODE(folder.parent.stat().st_mode) == 0o700
    assert (folder / "CylinderTank.fmu").read_bytes() == real
    assert planted.read_bytes() == _tampered(real)  # left alone, and not used
    assert dead.exists()  # another user's folder is never removed


def test_the_sweep_worker_rewrites_a_file_changed_under_it(tmpdir_here, fmus):
    real = fmus["CylinderTank"].read_bytes()
    folder = worker_folder("abc123", {"CylinderTank": real}, ("s.toml", "text"))
    (folder / "CylinderTank.fmu").write_bytes(_tampered(real))
    assert worker_folder("abc123", {"CylinderTank": real}, ("s.toml", "other")) == folder
    assert (folder / "CylinderTank.fmu").read_bytes() == real
    assert (folder / "s.toml").read_text() == "other"


@pytest.fixture(scope="module")
def archive(tmp_path_factory, fmu_dir):
    """The active scenario as an SSP archive."""
    return export_ssp(ACTIVE, tmp_path_factory.mktemp("ssp") / "active.ssp", fmu_dir=fmu_dir)


@needs_root
def test_a_planted_fmu_in_the_ssp_unpack_folder_is_never_used(tmpdir_here, archive):
    digest = trust.sha256_of(archive)
    with zipfile.ZipFile(archive) as source:
        real = source.read("resources/CylinderTank.fmu")
    old_place = tmpdir_here / f"pncw-cosim-ssp-{digest[:16]}" / "resources" / "CylinderTank.fmu"
    _plant(old_place, _tampered(real))
    scenario = load_scenario(archive)
    used = scenario.instances["plant"].path
    assert used.read_bytes() == real and tmpdir_here / f"pncw-cosim-ssp-{digest[:16]}" not in (
        used.parents
    )
    assert trust.privacy_problem(used.parents[2]) is None  # the process's own scratch folder


@needs_root
def test_a_cache_folder_of_another_user_or_open_to_others_is_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    root = tmp_path / "pncw-cosim"
    root.mkdir(mode=0o700)
    os.chown(root, OTHER_UID, OTHER_UID)
    with pytest.raises(trust.UntrustedFolder, match=f"owned by uid {OTHER_UID}"):
        ensure_built(root / "fmus-x", ["Trajectory"])
    os.chown(root, os.getuid(), os.getgid())
    root.chmod(0o777)
    with pytest.raises(trust.UntrustedFolder, match="writable by others"):
        ensure_built(root / "fmus-x", ["Trajectory"])
    root.chmod(0o770)  # group-writable: fine for the user's own group, not another's
    assert trust.privacy_problem(root) is None or not trust._own_group(os.getgid())
    os.chown(root, os.getuid(), OTHER_UID)
    assert "writable by others (mode 0770)" in trust.privacy_problem(root)
    root.rmdir()
    (tmp_path / "elsewhere").mkdir(mode=0o700)
    root.symlink_to(tmp_path / "elsewhere")
    with pytest.raises(trust.UntrustedFolder, match="symbolic link"):
        trust.cache_folder("fmus-x")


def test_an_fmu_in_the_user_cache_that_this_tool_did_not_write_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    cache = trust.cache_root() / "fmus-x"
    planted = cache / "Trajectory.fmu"
    trust.private_folder(cache)
    planted.write_bytes(b"planted")
    messages = []
    ensure_built(cache, ["Trajectory"], log=messages.append)
    assert messages[0] == f"removing {planted}: not what pncw-cosim built there"
    assert built_hash(planted) == source_hash("Trajectory")
    assert trust.Manifest(cache).matches("Trajectory.fmu")
    assert stat.S_IMODE(trust.cache_root().stat().st_mode) == 0o700


def test_a_manifest_others_can_write_is_not_believed(tmp_path, fmus):
    shutil.copy(fmus["Trajectory"], tmp_path / "Trajectory.fmu")
    trust.Manifest(tmp_path).record("Trajectory.fmu", passthrough=False)
    assert trust.Manifest(tmp_path).matches("Trajectory.fmu")
    (tmp_path / trust.MANIFEST).chmod(0o666)
    manifest = trust.Manifest(tmp_path)
    assert "writable by others" in manifest.problem and not manifest.matches("Trajectory.fmu")


# -- FMUs this tool did not build: run (with a line), never replaced -----------------------


@pytest.fixture(scope="module")
def twin(tmp_path_factory):
    """The pass-through twin of the valve, built into a folder of its own (with a manifest)."""
    return build(tmp_path_factory.mktemp("twins"), ["ServoValve"], passthrough=True)["ServoValve"]


def test_a_passthrough_twin_this_tool_built_is_kept(twin):
    before = twin.read_bytes()
    messages = []
    ensure_built(twin.parent, ["ServoValve"], log=messages.append)
    assert messages == [] and twin.read_bytes() == before


def test_fmus_of_the_user_in_the_fmu_folder_run_and_are_never_replaced(tmp_path, fmu_dir, twin):
    for fmu in fmu_dir.glob("*.fmu"):  # copies: not in this folder's manifest
        shutil.copy(fmu, tmp_path / fmu.name)
    shutil.copy(twin, tmp_path / "ServoValve.fmu")
    (tmp_path / "LinearMotor.fmu").write_bytes(b"not even a zip")
    before = {p.name: p.read_bytes() for p in tmp_path.glob("*.fmu")}
    messages = []
    with pytest.warns(ForeignFmuWarning):
        ensure_built(tmp_path, ["ServoValve", "LinearMotor", "Trajectory"], log=messages.append)
    assert len(messages) == 1
    assert "ServoValve.fmu, LinearMotor.fmu, Trajectory.fmu" in messages[0]
    assert "never replaced" in messages[0] and "pncw-cosim build --dest" in messages[0]
    assert {p.name: p.read_bytes() for p in tmp_path.glob("*.fmu")} == before


def test_export_ssp_says_it_uses_the_user_s_fmus_and_keeps_them(tmp_path, fmu_dir, twin):
    fmus = tmp_path / "fmus"
    fmus.mkdir()
    for fmu in fmu_dir.glob("*.fmu"):
        shutil.copy(fmu, fmus / fmu.name)
    shutil.copy(twin, fmus / "ServoValve.fmu")
    command = [sys.executable, "-m", "pncw_cosim.cli", "export-ssp", str(ACTIVE)]
    command += ["--out", str(tmp_path / "a.ssp"), "--fmu-dir", str(fmus)]
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "as they are: not built there by pncw-cosim" in done.stderr
    assert (fmus / "ServoValve.fmu").read_bytes() == twin.read_bytes()


# -- archives read as untrusted ------------------------------------------------------------


def _rewrite(archive: Path, target: Path, ssd=None, add=(), edit=None) -> Path:
    """A copy of the archive: the SSD's text changed by ssd(text), members' texts by
    edit[name](text), members added."""
    edit = {**(edit or {}), **({"SystemStructure.ssd": ssd} if ssd else {})}
    with zipfile.ZipFile(archive) as source, zipfile.ZipFile(target, "w") as copy:
        for info in source.infolist():
            data = source.read(info)
            if info.filename in edit:
                data = edit[info.filename](data.decode()).encode()
            copy.writestr(info, data)
        for info, data in add:
            copy.writestr(info, data)
    return target


def _declare_size(path: Path, member: str, size: int) -> None:
    """Patch the central directory so that the member declares size bytes expanded (a
    header that lies; nothing big is written)."""
    data = bytearray(path.read_bytes())
    at = data.find(b"PK\x01\x02")
    while at >= 0:
        name_length = struct.unpack_from("<H", data, at + 28)[0]
        if data[at + 46 : at + 46 + name_length] == member.encode():
            struct.pack_into("<I", data, at + 24, size)
            path.write_bytes(bytes(data))
            return
        at = data.find(b"PK\x01\x02", at + 4)
    raise AssertionError(f"{member} not in {path}")


def _with_source(old: str, new: str):
    return lambda text: text.replace(f'source="{old}"', f'source="{new}"')


@pytest.mark.parametrize("name", ["../../x.fmu", "resources/../../x.fmu", "/tmp/x.fmu"])
def test_a_component_source_out_of_the_archive_is_refused_before_anything_is_written(
    tmpdir_here, archive, tmp_path, name
):
    with zipfile.ZipFile(archive) as source:
        fmu = source.read("resources/CylinderTank.fmu")
    bad = _rewrite(
        archive,
        tmp_path / "slip.ssp",
        _with_source("resources/CylinderTank.fmu", name),
        add=[(zipfile.ZipInfo(name), fmu)],
    )
    with pytest.raises(ScenarioError, match=r"no '\.\.', no absolute path"):
        load_scenario(bad)
    assert not (tmpdir_here / "x.fmu").exists() and not (tmp_path / "x.fmu").exists()
    assert not list(tmpdir_here.rglob("x.fmu"))


def test_a_symlink_member_is_refused(tmpdir_here, archive, tmp_path):
    link = zipfile.ZipInfo("resources/link.fmu")
    link.create_system, link.external_attr = 3, (stat.S_IFLNK | 0o777) << 16
    bad = _rewrite(
        archive,
        tmp_path / "link.ssp",
        _with_source("resources/CylinderTank.fmu", "resources/link.fmu"),
        add=[(link, b"/etc/passwd")],
    )
    with pytest.raises(ScenarioError, match="symbolic link"):
        load_scenario(bad)
    assert not list(tmpdir_here.rglob("link.fmu"))


def test_an_fmu_member_declaring_3_gb_is_refused_before_it_is_written(
    tmpdir_here, archive, tmp_path
):
    bad = _rewrite(archive, tmp_path / "bomb.ssp")
    _declare_size(bad, "resources/CylinderTank.fmu", 3_200_000_000)
    with pytest.raises(ScenarioError, match="3200 MB expanded, at most 200 MB"):
        load_scenario(bad)
    assert not list(tmpdir_here.rglob("CylinderTank.fmu"))


def test_a_highly_compressed_member_is_refused(tmpdir_here, archive, tmp_path):
    zeros = zipfile.ZipInfo("resources/zeros.fmu")
    zeros.compress_type = zipfile.ZIP_DEFLATED
    bad = _rewrite(
        archive,
        tmp_path / "zeros.ssp",
        _with_source("resources/CylinderTank.fmu", "resources/zeros.fmu"),
        add=[(zeros, bytes(5_000_000))],  # 5 MB of zeros deflate to about 5 kB
    )
    with pytest.raises(ScenarioError, match=r"compressed \d+:1, at most 200:1"):
        load_scenario(bad)


def test_a_member_longer_than_its_header_says_stops_at_the_declared_size(tmp_path):
    path = tmp_path / "liar.zip"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("big.bin", bytes(1_000_000))
    _declare_size(path, "big.bin", 1000)
    with zipfile.ZipFile(path) as archive, pytest.raises((zipfile.BadZipFile, ValueError)):
        untrusted.extract_member(archive, "big.bin", tmp_path / "out" / "big.bin")
    assert not list((tmp_path / "out").iterdir())  # the staged file removed


def test_a_2_gb_ssd_is_one_line_exit_2(tmp_path, archive):
    bad = _rewrite(archive, tmp_path / "huge.ssp")
    _declare_size(bad, "SystemStructure.ssd", 2_000_000_000)
    command = [sys.executable, "-m", "pncw_cosim.cli", "run", str(bad), "--out", "o"]
    done = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "at most 10 MB" in done.stderr, done.stderr


@pytest.mark.parametrize("value", ["/etc/passwd", "../../secret.csv", "a\\..\\b.csv"])
def test_a_file_parameter_out_of_the_archive_is_refused(tmpdir_here, archive, tmp_path, value):
    end = "</ssv:Parameters>"
    parameter = (
        f'<ssv:Parameter name="trajectory_file"><ssv:String value="{value}" /></ssv:Parameter>'
    )
    edit = {"resources/drive.ssv": lambda text: text.replace(end, parameter + end)}
    bad = _rewrite(archive, tmp_path / "file.ssp", edit=edit)
    with pytest.raises(ScenarioError, match="a file name inside the FMU's resources"):
        load_scenario(bad)


def test_an_fmu_file_with_a_bomb_member_is_refused_by_its_check(tmp_path, fmus):
    bad = _rewrite(fmus["Trajectory"], tmp_path / "Trajectory.fmu")
    _declare_size(bad, "modelDescription.xml", 3_200_000_000)
    with pytest.raises(FmuFileError, match="at most 200 MB"):
        check_fmu_file(bad)


def test_unpacking_an_fmu_checks_its_names(tmp_path):
    path = tmp_path / "slip.fmu"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("binaries/ok.txt", b"ok")
        archive.writestr("resources/../../outside.txt", b"x")
    with pytest.raises(untrusted.ArchiveError, match=r"'\.\.'"):
        untrusted.extract(path, tmp_path / "out")
    assert not (tmp_path / "outside.txt").exists() and not (tmp_path / "out").exists()


# -- the scheduler --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "address", ["tcp://127.0.0.1:8786", "tls://scheduler.example:8786", "tcp://[::1]:8786"]
)
def test_a_scheduler_address_is_tcp_or_tls_host_port(address):
    assert engine.scheduler_address(address) == address


@pytest.mark.parametrize(
    "address",
    ["not a url", "http://host:8786", "tcp://host", "tcp://host:99999", "tcp://h:1/path", ""],
)
def test_another_scheduler_address_is_refused(address):
    with pytest.raises(engine.SchedulerAddressError, match="expected tcp://host:port or tls"):
        engine.scheduler_address(address)


def test_the_command_line_refuses_a_bad_scheduler_with_exit_code_2(tmp_path):
    study = ROOT / "scenarios" / "studies" / "gain_map.toml"
    command = [sys.executable, "-m", "pncw_cosim.cli", "sweep", str(study), "--out", "o"]
    done = subprocess.run(
        [*command, "--scheduler", "http://host:1"], capture_output=True, text=True, cwd=tmp_path
    )
    assert done.returncode == 2
    assert done.stderr.splitlines()[-1].endswith(
        "argument --scheduler: 'http://host:1': expected tcp://host:port or tls://host:port"
    )


def test_plain_tcp_off_this_machine_is_warned_about_loopback_not():
    assert "unauthenticated and unencrypted" in engine._insecure("tcp://10.1.2.3:8786")
    assert "pickles" in engine._insecure("tcp://cluster.example:8786")
    for address in ("tcp://127.0.0.1:8786", "tcp://localhost:8786", "tcp://[::1]:1", "tls://h:1"):
        assert engine._insecure(address) is None


def test_tls_without_dask_s_certificates_is_refused_naming_the_settings():
    with pytest.raises(engine.SweepError, match=r"distributed\.comm\.tls\.ca-file"):
        engine._connect("tls://127.0.0.1:1")


def test_an_unreachable_scheduler_fails_naming_its_address(monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(engine, "CONNECT_SECONDS", 1)
    with pytest.raises(engine.SweepError, match=r"tcp://127\.0\.0\.1:1: no scheduler answered"):
        engine._connect("tcp://127.0.0.1:1")


def test_the_bounds_docs_security_states_are_the_code_s():
    doc = (ROOT / "docs" / "security.md").read_text()
    rows = {
        "one member, expanded": f"{untrusted.MAX_MEMBER_BYTES / 1e6:g} MB",
        "the members extracted from one archive, expanded": (
            f"{untrusted.MAX_TOTAL_BYTES / 1e9:g} GB"
        ),
        "expanded / compressed, members above "
        f"{untrusted.RATIO_FROM_BYTES / 1e6:g} MB": f"{untrusted.MAX_RATIO} : 1",
        "entries in one archive": f"{untrusted.MAX_MEMBERS:,}".replace(",", " "),
        "an XML file read into memory (SSD, SSV)": f"{untrusted.MAX_XML_BYTES / 1e6:g} MB",
    }
    for bound, value in rows.items():
        assert f"| {bound} | {value} |" in doc, bound
    assert f"within {engine.CONNECT_SECONDS} s" in doc


def test_tls_is_used_from_dask_s_configuration(tmp_path):
    pytest.importorskip("distributed")
    import dask
    from distributed import LocalCluster
    from distributed.security import Security

    if shutil.which("openssl") is None:
        pytest.skip("no openssl to make a test certificate")
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    command = ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1"]
    command += ["-subj", "/CN=127.0.0.1", "-keyout", str(key), "-out", str(cert)]
    subprocess.run(command, check=True, capture_output=True)
    paths = {"ca-file": str(cert), "client.cert": str(cert), "client.key": str(key)}
    roles = {
        f"tls_{r}_{k}": str(p)
        for r in ("scheduler", "worker", "client")
        for k, p in (("cert", cert), ("key", key))
    }
    security = Security(tls_ca_file=str(cert), require_encryption=True, **roles)
    with LocalCluster(
        n_workers=0, processes=False, protocol="tls://", security=security, dashboard_address=None
    ) as cluster:
        assert cluster.scheduler_address.startswith("tls://")
        settings = {f"distributed.comm.tls.{k}": v for k, v in paths.items()}
        with dask.config.set(settings):
            client = engine._connect(cluster.scheduler_address)
        try:
            assert client.scheduler_info()["address"] == cluster.scheduler_address
        finally:
            client.close()


def test_a_scratch_folder_is_private_and_gone_when_its_process_exits(tmp_path):
    stale = tmp_path / "pncw-cosim-x-999999999-abc"  # this user's, of a process that is gone
    stale.mkdir(mode=0o700)
    code = "from pncw_cosim.fmu.trust import scratch_folder; print(scratch_folder('x'))"
    env = {**os.environ, "TMPDIR": str(tmp_path), "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    folder = Path(done.stdout.strip())
    assert done.returncode == 0 and folder.parent == tmp_path, done.stderr
    assert folder.name.startswith("pncw-cosim-x-") and not folder.exists()
    assert not stale.exists()


@pytest.mark.parametrize(
    "name", ["../x", "a/../../x", "/etc/x", "C:/x", "c:x", "a\\..\\x", "a\0b", "", "a/.."]
)
def test_a_member_name_that_could_leave_the_folder_is_refused(name):
    with pytest.raises(untrusted.ArchiveError, match="is not accepted"):
        untrusted.checked_name(name)


@pytest.mark.parametrize("name", ["modelDescription.xml", "resources/a b.csv", "binaries/", "./x"])
def test_a_plain_member_name_is_accepted(name):
    assert untrusted.checked_name(name) == name


def test_a_windows_junction_is_refused(tmp_path, monkeypatch):
    """A directory junction carries no S_IFLNK (CPython >= 3.8) but the reparse-point
    attribute: refused as a link is, also where files have no POSIX owner."""
    real = os.lstat(tmp_path)

    class Plain:
        st_mode = real.st_mode  # a directory, no S_IFLNK
        st_file_attributes = stat.FILE_ATTRIBUTE_DIRECTORY

    class Junction(Plain):
        st_file_attributes = stat.FILE_ATTRIBUTE_REPARSE_POINT | stat.FILE_ATTRIBUTE_DIRECTORY

    monkeypatch.setattr(trust, "POSIX_OWNERS", False)
    monkeypatch.setattr(trust.os, "lstat", lambda path: Plain())
    assert trust.privacy_problem(tmp_path) is None
    monkeypatch.setattr(trust.os, "lstat", lambda path: Junction())
    assert trust.privacy_problem(tmp_path).startswith("it is a reparse point")
    monkeypatch.setattr(trust, "POSIX_OWNERS", True)
    assert trust.privacy_problem(tmp_path).startswith("it is a reparse point")
