"""Which files a robot's meshes may be read from, checked before any is read.

Meshes resolve against the URDF's own directory and the ``package_dirs`` the user names
(for example-robot-data robots, its package directory only), never a directory above them:
a URDF under ``/tmp`` must not be able to pull ``/var/...`` into an exported page.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError, RobotModelError

__all__ = ["MeshPathError", "check_mesh_paths"]


class MeshPathError(ConfigError, RobotModelError):
    """A mesh (or a texture it names) lies outside the directories a robot's meshes may be read from.

    A :class:`~cyclic_arm.errors.ConfigError` (the fix is a setting, ``[robot] package_dirs``) and,
    for callers that caught it before, a :class:`~cyclic_arm.errors.RobotModelError`.
    """


#: Robots shipped in ``urdf/`` with this package: name -> file name.


def _allowed_roots(urdf: Path, package_dirs: tuple[str, ...], roots: tuple[str, ...] | None) -> list[Path]:
    """The directories meshes may be read from, resolved: ``roots``, else ``package_dirs`` and the URDF's directory."""
    named = roots if roots is not None else (*package_dirs, str(urdf.parent))
    return [Path(p).expanduser().resolve() for p in named]


def _candidates(name: str, urdf: Path, package_dirs: tuple[str, ...]) -> list[Path]:
    """Where Pinocchio looks for the mesh URI ``name``, in its order.

    ``package://`` and ``model://`` search ``package_dirs``; ``file://`` and an absolute path
    are taken as they are; a relative path is searched in ``package_dirs`` (Pinocchio's rule)
    and, for the reader's sake, in the URDF's directory.
    """
    scheme, sep, rest = name.partition("://")
    if sep:
        if scheme in ("package", "model"):
            return [Path(p) / rest for p in package_dirs]
        if scheme == "file":
            return [Path(rest)]
        raise MeshPathError(
            f"mesh {name!r} of {str(urdf)!r} has a URI scheme {scheme!r} that is not read "
            "(use package://, file:// or a path)",
            field="robot.package_dirs",
        )
    if Path(name).is_absolute():
        return [Path(name)]
    return [Path(p) / name for p in package_dirs] + [urdf.parent / name]


def _dae_textures(dae: Path) -> list[Path]:
    """The image files a Collada mesh names (meshcat's viewer embeds them in the page), resolved.

    Read the way Pinocchio's meshcat viewer reads them: every ``init_from`` under
    ``library_images``, relative to the mesh's directory.
    """
    import xml.etree.ElementTree as ET

    try:
        lib = ET.parse(dae).find("{http://www.collada.org/2005/11/COLLADASchema}library_images")
    except (ET.ParseError, OSError):  # the viewer cannot parse it either, so embeds nothing
        return []
    if lib is None:
        return []
    found = [Path(e.text) for e in lib.iter() if "init_from" in e.tag and e.text]
    return [(p if p.is_absolute() else dae.parent / p).resolve() for p in found]


def _refuse(name: str, path: Path, urdf: Path, roots: list[Path], what: str = "mesh") -> MeshPathError:
    return MeshPathError(
        f"{what} {name!r} of {str(urdf)!r} is {str(path)!r}, outside the package directories "
        f"({', '.join(str(r) for r in roots)}); refusing to read it. To allow it, add its folder "
        f"{str(path.parent)!r} to [robot] package_dirs (load_robot(..., package_dirs=[...]))",
        field="robot.package_dirs",
    )


def check_mesh_paths(urdf: Path, package_dirs: tuple[str, ...], *, roots: tuple[str, ...] | None = None) -> list[Path]:
    """Resolve every mesh of ``urdf`` and refuse any that lies outside the allowed directories.

    The allowed roots are ``roots`` when given, else ``package_dirs`` and the URDF's own
    directory, and nothing above them: a mesh is read, and embedded in an exported HTML page,
    only from a directory the user or the loader named. Each place Pinocchio may take the
    mesh from (every ``package_dirs`` entry, in order) is resolved, symbolic links included,
    and must lie inside a root; so must the textures a Collada mesh names. A mesh found in
    none of those places is refused too, since Pinocchio would then search the ROS package
    paths of the environment.

    Returns:
        The resolved mesh paths [files], the one Pinocchio loads for each mesh.

    Raises:
        MeshPathError: a ``ConfigError`` (field ``robot.package_dirs``) naming the file and
            how to allow its folder.
        RobotModelError: the URDF does not parse.
    """
    import xml.etree.ElementTree as ET

    urdf = Path(urdf)
    allowed = _allowed_roots(urdf, tuple(package_dirs), roots)
    try:
        tree = ET.parse(urdf)
    except ET.ParseError as exc:
        raise RobotModelError(f"cannot parse URDF {str(urdf)!r}: {exc}", field="robot.urdf") from exc

    def inside(path: Path) -> bool:
        return any(path.is_relative_to(r) for r in allowed)

    found = []
    for elem in [*tree.iter("mesh"), *tree.iter("texture")]:
        name = elem.get("filename", "")
        if not name:
            continue
        what = "mesh" if elem.tag == "mesh" else "texture"
        candidates = [c.resolve() for c in _candidates(name, urdf, tuple(package_dirs))]
        existing = [c for c in candidates if c.is_file()]
        for c in existing or candidates:
            if not inside(c):
                raise _refuse(name, c, urdf, allowed, what)
        if not existing and what == "texture":  # the viewer does not read URDF textures: only a found one matters
            continue
        if not existing:
            raise MeshPathError(
                f"{what} {name!r} of {str(urdf)!r} is not found under the package directories "
                f"({', '.join(str(r) for r in allowed)}); add the folder that holds it to [robot] package_dirs",
                field="robot.package_dirs",
            )
        path = existing[0]
        if path.suffix.lower() == ".dae":
            for tex in _dae_textures(path):
                if not inside(tex):
                    raise _refuse(f"{name} -> texture", tex, urdf, allowed, what)
        if what == "mesh":
            found.append(path)
    return found
