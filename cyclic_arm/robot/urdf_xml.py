"""A URDF's XML as Pinocchio's parser reads it: undeclared prefixes allowed, extensions left out.

urdfdom (behind Pinocchio) reads XML with tinyxml, which does not check namespaces: URDFs from
other collections carry extension elements and attributes under prefixes they never declare
(the UR e-series files have ``drake:`` tags). Python's ``xml.etree`` refuses those files
("unbound prefix"). :func:`read_urdf` parses what Pinocchio parses: it declares each undeclared
prefix on the root, parses, and drops every namespaced element and attribute (no URDF element
is namespaced, so they are other tools' extensions that neither Pinocchio nor MuJoCo read).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

__all__ = ["read_urdf"]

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
    return text[:root.end()] + decl + text[root.end():]


def _strip_extensions(root: ET.Element) -> None:
    for node in root.iter():
        for child in [c for c in node if isinstance(c.tag, str) and c.tag.startswith("{")]:
            node.remove(child)
        for key in [k for k in node.attrib if k.startswith("{")]:
            del node.attrib[key]


def read_urdf(source: str | Path) -> ET.ElementTree:
    """Parse the URDF file ``source`` as Pinocchio would: extensions under undeclared prefixes left out.

    Raises:
        OSError: the file cannot be read.
        ET.ParseError: the XML is malformed in a way no prefix explains.
    """
    text = Path(source).read_text(encoding="utf-8", errors="surrogateescape")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        if "unbound prefix" not in str(exc):
            raise
        root = ET.fromstring(_declare(text))
    _strip_extensions(root)
    return ET.ElementTree(root)
