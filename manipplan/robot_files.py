"""Robot model files: ``package://`` resolution, URDF facts, SRDF discovery, loading the
Pinocchio model and its collision geometry (cached per file), with backend errors turned into
:class:`~manipplan.errors.RobotError`s that name the file.

``package://NAME/rest`` is looked up, in order, in: the folders given (robot config
``package_dirs``), the URDF's own folder and every folder above it (``NAME/`` found there, or a
folder whose ``package.xml`` declares ``<name>NAME</name>``), the folders of ``ROS_PACKAGE_PATH``,
and example-robot-data's ``share/`` folder.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from .errors import RobotError
from .registry import RobotSpec
from .srdf import Srdf, parse_srdf

PACKAGE_PREFIX = "package://"
DEFAULT_ACCELERATION_LIMIT = 5.0  # [rad/s^2 or m/s^2], used only when the config gives none
DEFAULT_JERK_LIMIT = 5000.0  # [rad/s^3 or m/s^3], used only when the config gives none


@cache
def example_robot_data_share() -> Path | None:
    """The ``share/`` folder of the installed example-robot-data wheel (holds its URDFs/meshes).

    The wheel ships no Python loader; its files live under ``cmeel.prefix/share`` in
    site-packages. Returns ``None`` if the package is not installed.
    """
    from importlib import metadata

    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return None
    for rel in ("cmeel.prefix/share", "share"):
        p = Path(str(dist.locate_file(rel)))
        if (p / "example-robot-data").is_dir():
            return p
    return None


def package_dirs(extra: tuple[str, ...] | list[str] = ()) -> list[str]:
    """Folders that ``package://NAME/...`` URIs are resolved against."""
    dirs = [str(Path(d)) for d in extra]
    share = example_robot_data_share()
    if share is not None:
        dirs.append(str(share))
    return dirs


def _package_xml_name(folder: Path) -> str | None:
    """The ``<name>`` of ``folder/package.xml`` (a ROS package), or None."""
    import xml.etree.ElementTree as ET

    px = folder / "package.xml"
    try:
        if not px.is_file():
            return None
        el = ET.parse(px).getroot().find("name")
    except (ET.ParseError, OSError, ValueError):
        return None
    return el.text.strip() if el is not None and el.text else None


def ros_package_path() -> list[Path]:
    """The folders of ``ROS_PACKAGE_PATH`` (``:``-separated), as given."""
    return [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p.strip()]


def package_candidates(uri: str, dirs: list[str], urdf_dir: Path | None = None) -> list[Path]:
    """Where ``package://NAME/rest`` may be, in search order (see the module docstring)."""
    rel = uri[len(PACKAGE_PREFIX):].lstrip("/")
    name, _, rest = rel.partition("/")
    out: list[Path] = []
    for d in map(Path, dirs):
        out.append(d / rel)
        if d.name == name and rest:
            out.append(d / rest)
    if urdf_dir is not None:
        for a in [urdf_dir, *urdf_dir.parents]:
            out.append(a / rel)
            if rest and (a.name == name or _package_xml_name(a) == name):
                out.append(a / rest)
    for e in ros_package_path():
        out.append(e / rel)
        if rest and (e.name == name or _package_xml_name(e) == name):
            out.append(e / rest)
        if rest:
            try:
                subs = sorted(c for c in e.iterdir() if c.is_dir())
            except OSError:
                subs = []
            out += [c / rest for c in subs if _package_xml_name(c) == name]
    return list(dict.fromkeys(out))


def resolve_uri(uri: str, dirs: list[str], urdf_dir: Path | None = None) -> Path:
    """Resolve a ``package://`` URI, ``file://`` URI or plain path to a file; error if it does
    not exist. ``urdf_dir``: the folder of the URDF that names it (relative paths and ROS-style
    package folders above it)."""
    if uri.startswith("file://"):
        uri = uri[len("file://"):]
    if uri.startswith(PACKAGE_PREFIX):
        cands = package_candidates(uri, dirs, urdf_dir)
        for p in cands:
            try:
                if p.is_file():
                    return p
            except (ValueError, OSError) as exc:  # NUL byte, name too long
                raise RobotError(f"not a usable package URI {uri!r}: {exc}") from None
        looked = ", ".join(dict.fromkeys(str(c.parent) for c in cands[:6])) or "none"
        raise RobotError(
            f"cannot resolve {uri}: not found (looked in {looked}"
            f"{' ...' if len(cands) > 6 else ''}). Pass package_dirs, set ROS_PACKAGE_PATH, or install "
            "the package that ships it."
        )
    try:
        p = Path(uri).expanduser()
        looked = [p]
        if not p.is_absolute() and urdf_dir is not None:
            looked = [urdf_dir / p, p.resolve()]
            if (urdf_dir / p).exists():
                p = urdf_dir / p
        exists, is_dir = p.exists(), p.is_dir()
    except (ValueError, OSError, RuntimeError) as exc:  # NUL byte, name too long, no home dir
        raise RobotError(f"not a usable file path {uri!r}: {exc}") from None
    if not exists:
        if len(looked) > 1:
            raise RobotError(f"file not found (looked in: {', '.join(map(str, looked))})")
        raise RobotError(f"file not found: {p}")
    if is_dir:
        raise RobotError(f"{p} is a directory, expected a file")
    return p


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    kind: str  # URDF type: revolute | continuous | prismatic | fixed | floating | planar
    parent: str
    child: str
    mimic: tuple[str, float, float] | None = None  # (leader, multiplier, offset)


@dataclass(frozen=True)
class UrdfFacts:
    """What the URDF XML says that Pinocchio's model does not keep: joint types (fixed joints
    too), mimic relations and the root link."""

    path: str
    root_link: str
    joints: dict[str, UrdfJoint]
    links: tuple[str, ...]

    @property
    def fixed_joints(self) -> list[str]:
        return [n for n, j in self.joints.items() if j.kind == "fixed"]

    @property
    def mimic(self) -> dict[str, tuple[str, float, float]]:
        return {n: j.mimic for n, j in self.joints.items() if j.mimic is not None}


@cache
def urdf_facts(urdf: str) -> UrdfFacts:
    root = _urdf_xml(urdf)
    links = tuple(lk.get("name", "") for lk in root.findall("link"))
    joints: dict[str, UrdfJoint] = {}
    children = set()
    for j in root.findall("joint"):
        name = j.get("name", "")
        parent = (j.find("parent").get("link", "") if j.find("parent") is not None else "")
        child = (j.find("child").get("link", "") if j.find("child") is not None else "")
        children.add(child)
        m = j.find("mimic")
        mimic = None
        if m is not None and m.get("joint"):
            try:
                mimic = (m.get("joint", ""), float(m.get("multiplier", "1")), float(m.get("offset", "0")))
            except ValueError:
                raise RobotError(f"URDF {urdf}: joint {name!r}: <mimic> multiplier/offset must be numbers, got "
                                 f"{m.get('multiplier')!r} / {m.get('offset')!r}") from None
        joints[name] = UrdfJoint(name, j.get("type", ""), parent, child, mimic)
    roots = [lk for lk in links if lk not in children]
    if len(roots) != 1:
        raise RobotError(f"URDF {urdf}: expected one root link (a link that is no joint's child), found "
                         f"{len(roots)}: {', '.join(roots[:6]) or 'none'}")
    return UrdfFacts(urdf, roots[0], joints, links)


def find_srdf_beside(urdf: Path) -> Path | None:
    """The SRDF that goes with a URDF: ``<stem>.srdf`` beside it, else the only ``*.srdf`` beside
    it, else ``<stem>.srdf`` in a sibling ``config/`` or ``srdf/`` folder."""
    cands = [urdf.with_suffix(".srdf"), urdf.parent / f"{urdf.stem}.srdf.xml"]
    for c in cands:
        if c.is_file():
            return c
    try:
        here = sorted(urdf.parent.glob("*.srdf"))
    except OSError:
        here = []
    if len(here) == 1:
        return here[0]
    for sub in ("config", "srdf"):
        c = urdf.parent.parent / sub / f"{urdf.stem}.srdf"
        if c.is_file():
            return c
    return None


@contextlib.contextmanager
def _captured_stderr() -> Iterator[list[str]]:
    """Capture what C++ code (urdfdom, assimp) prints on file descriptor 2; the text is put in
    the yielded list. Callers re-print it on success and fold it into the error on failure."""
    out: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no usable fd 2 (embedded interpreters): capture nothing
        yield out
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode("utf-8", "replace"))


def _cpp_message(exc: BaseException, captured: str = "") -> str:
    """The useful lines of a backend exception (coal/assimp put file/line noise around them)."""
    lines = [ln.strip() for ln in (str(exc) + "\n" + captured).splitlines()]
    keep = []
    for ln in lines:
        if not ln or ln.startswith(("From file:", "in function:", "at line:", "at line ", "Hint:", ".")):
            continue
        ln = ln.removeprefix("message: ").removeprefix("Error:").strip()
        if ln and ln not in keep:
            keep.append(ln)
    return "; ".join(keep[:3]) or type(exc).__name__


def _urdf_xml(urdf: str) -> Any:
    """The parsed URDF XML root, or a RobotError saying what is wrong with the file."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(urdf).getroot()
    except ET.ParseError as exc:
        raise RobotError(f"URDF {urdf} is not valid XML: {exc}") from None
    except OSError as exc:
        raise RobotError(f"cannot read URDF {urdf}: {exc}") from None
    if root.tag != "robot":
        raise RobotError(f"URDF {urdf}: root element must be <robot>, found <{root.tag}>")
    if root.find("link") is None:
        raise RobotError(f"URDF {urdf} has no <link> elements; a robot needs at least one link")
    return root


def _resolved_urdf_text(urdf: str, pkg_dirs: tuple[str, ...]) -> str:
    """The URDF with every collision mesh filename replaced by the absolute path it resolves
    to (so Pinocchio needs no package folders); a RobotError names the first missing mesh."""
    import xml.etree.ElementTree as ET

    root = _urdf_xml(urdf)
    base = Path(urdf).parent
    for link in root.findall("link"):
        for k, mesh in enumerate(link.findall("collision/geometry/mesh")):
            fn = mesh.get("filename") or ""
            try:
                p = resolve_uri(fn, list(pkg_dirs), base)
            except RobotError as exc:
                raise RobotError(
                    f"URDF {urdf}: link {link.get('name')!r} collision[{k}] mesh {fn!r}: {exc}. Check the "
                    "path, or give package_dirs / ROS_PACKAGE_PATH for package:// URIs."
                ) from None
            mesh.set("filename", str(p.resolve()))
    return ET.tostring(root, encoding="unicode")


@cache
def _load_model_cached(urdf: str, pkg_dirs: tuple[str, ...]) -> tuple[Any, Any]:
    import pinocchio as pin

    text = _resolved_urdf_text(urdf, pkg_dirs)  # also: clear messages for files that are not URDF
    err: Exception | None = None
    with _captured_stderr() as said:
        try:
            model = pin.buildModelFromUrdf(urdf)
        except (ValueError, RuntimeError) as exc:
            err = exc
    if err is not None:
        raise RobotError(f"cannot load URDF {urdf}: {_cpp_message(err, said[0] if said else '')}") from err
    if said and said[0].strip():
        sys.stderr.write(said[0])
    key = _geometry_key(text)
    geom = _cached_geometry(key, model)
    if geom is not None:
        return model, geom
    with _captured_stderr() as said:
        try:
            geom = pin.buildGeomFromUrdfString(model, text, pin.COLLISION)
            err = None
        except (ValueError, RuntimeError, OSError) as exc:
            err = exc
    if err is not None:
        raise RobotError(
            f"cannot load the collision geometry of {urdf}: {_cpp_message(err, said[0] if said else '')} "
            "(is every collision mesh a mesh file: STL, DAE, OBJ, ...?)"
        ) from err
    if said and said[0].strip():
        sys.stderr.write(said[0])
    if key is not None:
        from . import _cache

        _cache.save_file("geometry", key, ".bin", geom.saveToBinary)
    return model, geom


_MESH_FILE = re.compile(r'filename="([^"]*)"')


def _geometry_key(text: str) -> str | None:
    """The disk-cache key of a URDF's collision model: the resolved URDF text (absolute mesh
    paths), every mesh file's content, and pinocchio's and coal's versions (None: no cache)."""
    from . import _cache

    if _cache.cache_dir() is None:
        return None
    import coal
    import pinocchio as pin

    meshes = sorted(set(_MESH_FILE.findall(text)))
    return _cache.key("geometry", text, [(m, _cache.file_digest(m)) for m in meshes],
                      pin.__version__, getattr(coal, "__version__", "?"))


def _cached_geometry(key: str | None, model: Any) -> Any:  # noqa: ANN401 - pin.Model -> pin.GeometryModel | None
    """The collision model built before for the same key (``GeometryModel.saveToBinary``: the
    meshes' BVH models included, ~1 ms to read instead of ~25 ms to build a Panda's), or None."""
    from . import _cache

    path = _cache.entry_path("geometry", key, ".bin") if key is not None else None
    if path is None or not path.is_file():
        return None
    import pinocchio as pin

    try:
        geom = pin.GeometryModel()
        geom.loadFromBinary(str(path))
    except Exception:  # noqa: BLE001 - a corrupt or foreign entry: build it again
        return None
    if any(not 0 <= int(go.parentJoint) < model.njoints or not 0 <= int(go.parentFrame) < model.nframes
           for go in geom.geometryObjects):
        return None
    return geom


def _load_model(spec: RobotSpec) -> tuple[Any, Any, Srdf | None, Path]:
    dirs = package_dirs(spec.package_dirs)
    try:
        urdf = resolve_uri(spec.urdf, dirs)
    except RobotError as exc:
        where = f" (robot config {spec.source})" if spec.source else ""
        raise RobotError(f"URDF of robot {spec.name!r}{where}: {exc}") from None
    srdf = None
    if spec.srdf:
        srdf = parse_srdf(resolve_uri(spec.srdf, dirs, urdf.parent))
    model, geom = _load_model_cached(str(urdf), tuple(dirs))
    return model, geom, srdf, urdf

