"""A URDF's XML as Pinocchio's parser reads it: undeclared prefixes allowed, extensions left out.

urdfdom (behind Pinocchio) reads XML with tinyxml, which does not check namespaces: URDFs from
other collections carry extension elements and attributes under prefixes they never declare
(the UR e-series files have ``drake:`` tags). Python's ``xml.etree`` refuses those files
("unbound prefix"). :func:`read_urdf` parses what Pinocchio parses: it declares each undeclared
prefix on the root, parses, and drops every namespaced element and attribute (no URDF element
is namespaced, so they are other tools' extensions that neither Pinocchio nor MuJoCo read).

The file is read once, from one descriptor, as a regular file of at most :data:`MAX_URDF_BYTES`
(:func:`read_urdf_text`), so that the text checked is the text parsed: :func:`parse_urdf` parses
that text, and the loader hands the same text to Pinocchio.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

from ..io import read_regular_file

__all__ = ["MAX_URDF_BYTES", "parse_urdf", "read_urdf", "read_urdf_text"]

#: Largest URDF read [bytes]: the largest of example-robot-data's is under 1 MiB.
MAX_URDF_BYTES = 32 * 1024**2

#: Prefixes of element and attribute names, ``<drake:x`` or `` drake:x=``.
_PREFIX = re.compile(r"(?:<|\s)([A-Za-z_][\w.-]*):[A-Za-z_][\w.-]*(?=[\s=/>])")
#: Namespace declarations, ``xmlns:drake=``.
_DECLARED = re.compile(r"xmlns:([A-Za-z_][\w.-]*)\s*=")
#: The root element's opening tag: after the XML declaration, comments and a doctype.
_ROOT = re.compile(r"<(?![?!])[A-Za-z_][\w.:-]*")


def _declare(text: str) -> str:
    """``text`` with every undeclared prefix declared on the root element."""
    used = set(_PREFIX.findall(text)) - {"xmlns", "xml"}
    missing = sorted(used - set(_DECLARED.findall(text)))
    root = _ROOT.search(text)
    if not missing or root is None:
        return text
    decl = "".join(f' xmlns:{p}="urn:cyclic-arm:undeclared:{p}"' for p in missing)
    return text[: root.end()] + decl + text[root.end() :]


def _strip_extensions(root: ET.Element) -> None:
    for node in root.iter():
        for child in [c for c in node if isinstance(c.tag, str) and c.tag.startswith("{")]:
            node.remove(child)
        for key in [k for k in node.attrib if k.startswith("{")]:
            del node.attrib[key]


def read_urdf_text(source: str | Path) -> str:
    """The text of the URDF file ``source``, read once from one descriptor (undecodable bytes kept as escapes).

    Raises:
        OSError: the file cannot be read; :class:`~cyclic_arm.io.FileRefused` (an OSError) when it is
            not a regular file (a directory, a FIFO, a device) or exceeds :data:`MAX_URDF_BYTES`.
    """
    return read_regular_file(source, limit=MAX_URDF_BYTES).decode("utf-8", errors="surrogateescape")


def parse_urdf(text: str) -> ET.ElementTree:
    """Parse the URDF ``text`` as Pinocchio would: extensions under undeclared prefixes left out.

    Raises:
        ET.ParseError: the XML is malformed in a way no prefix explains.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        if "unbound prefix" not in str(exc):
            raise
        root = ET.fromstring(_declare(text))
    _strip_extensions(root)
    return ET.ElementTree(root)


def read_urdf(source: str | Path) -> ET.ElementTree:
    """Read and parse the URDF file ``source`` (:func:`read_urdf_text`, :func:`parse_urdf`).

    Raises:
        OSError: the file cannot be read, is not a regular file or is too large.
        ET.ParseError: the XML is malformed in a way no prefix explains.
    """
    return parse_urdf(read_urdf_text(source))
