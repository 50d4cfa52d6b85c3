"""XML as text: where each element's tags and attribute values lie in the file.

A small scanner for editing an XML file in place, leaving every byte that is
not edited as it was (declaration, comments, indentation, attribute order and
quotes, line endings, final newline). It finds start tags, end tags, comments,
processing instructions, CDATA sections and the document type declaration;
the ``i``-th start tag is the ``i``-th element of the parsed document in
document order, which ``match_elements`` checks against lxml (tag names and
``sourceline``, the line where lxml saw the start tag end). ``apply_edits``
makes (start, end, replacement) edits; ``same_document`` compares the
result, parsed again, with the tree it should be.

Positions are offsets into the decoded text (``str``), end exclusive.
"""

from __future__ import annotations

import bisect
import re
from dataclasses import dataclass

from lxml import etree

__all__ = [
    "Attribute", "Comment", "ElementSpan", "XMLTextError", "apply_edits", "line_of", "line_prefix",
    "match_elements", "same_document", "scan", "whole_lines",
]

_NAME = r"[^\s/>!?=<\"']+"
_START = re.compile(
    rf"<({_NAME})((?:\s+{_NAME}\s*=\s*(?:\"[^\"]*\"|'[^']*'))*)\s*(/?)>", re.DOTALL
)
_ATTR = re.compile(rf"\s+({_NAME})\s*=\s*(?:\"([^\"]*)\"|'([^']*)')", re.DOTALL)
_END = re.compile(rf"</({_NAME})\s*>")


class XMLTextError(ValueError):
    """The text cannot be scanned, or does not match its parsed tree.

    Attributes:
        line: 1-based line of the problem, or ``None``.
        reason: What is wrong, in words.
    """

    def __init__(self, line: int | None, reason: str):
        self.line = line
        self.reason = reason
        super().__init__(f"line {line}: {reason}" if line is not None else reason)


@dataclass(frozen=True)
class Attribute:
    """One attribute of a start tag.

    Attributes:
        name: Attribute name as written.
        value: Raw value as written (entities not expanded).
        value_start: Offset of the value's first character (after the quote).
        value_end: Offset just past the value (at the closing quote).
        quote: The quote character, ``"`` or ``'``.
    """

    name: str
    value: str
    value_start: int
    value_end: int
    quote: str


@dataclass(frozen=True)
class ElementSpan:
    """Where one element lies in the text.

    Attributes:
        tag: Tag name as written.
        start: Offset of the start tag's ``<``.
        start_tag_end: Offset just past the start tag's ``>``.
        attrs_end: Offset just past the last attribute (or the tag name):
            where a new attribute goes.
        end: Offset just past the element (its end tag, or the ``/>``).
        attributes: The attributes in the order written.
        depth: 0 for the root element, 1 for its children, ...
        self_closing: ``<tag .../>``.
    """

    tag: str
    start: int
    start_tag_end: int
    attrs_end: int
    end: int
    attributes: tuple[Attribute, ...]
    depth: int
    self_closing: bool

    def attribute(self, name: str) -> Attribute | None:
        """The attribute called ``name``, or ``None``."""
        for a in self.attributes:
            if a.name == name:
                return a
        return None


@dataclass(frozen=True)
class Comment:
    """A comment ``<!--text-->``.

    Attributes:
        text: What is between ``<!--`` and ``-->``.
        start: Offset of ``<``.
        end: Offset just past ``>``.
        depth: Depth of the element it is in (-1: outside the root element).
    """

    text: str
    start: int
    end: int
    depth: int


def line_of(text: str, offset: int) -> int:
    """1-based line number of ``offset`` in ``text``."""
    return text.count("\n", 0, offset) + 1


#: libxml2 may cap ``sourceline`` here (older versions without big-line support).
_LINE_CAP = 65535


def _skip(text: str, pos: int, opener: str, closer: str) -> int:
    end = text.find(closer, pos + len(opener))
    if end < 0:
        raise XMLTextError(line_of(text, pos), f"unterminated {opener!r}")
    return end + len(closer)


def _skip_doctype(text: str, pos: int) -> int:
    depth, i, quote = 0, pos + 2, ""
    while i < len(text):
        c = text[i]
        if quote:
            quote = "" if c == quote else quote
        elif c in "\"'":
            quote = c
        elif c == "[":
            depth += 1
        elif c == "]":
            depth -= 1
        elif c == ">" and depth <= 0:
            return i + 1
        i += 1
    raise XMLTextError(line_of(text, pos), "unterminated document type declaration")


def scan(text: str) -> tuple[list[ElementSpan], list[Comment]]:
    """Every element (document order) and comment of an XML text.

    Raises:
        XMLTextError: a tag the scanner cannot read, or end tags that do not match.
    """
    elements: list[dict] = []
    comments: list[Comment] = []
    stack: list[int] = []
    pos = 0
    while True:
        pos = text.find("<", pos)
        if pos < 0:
            break
        if text.startswith("<!--", pos):
            end = _skip(text, pos, "<!--", "-->")
            comments.append(Comment(text[pos + 4:end - 3], pos, end, len(stack) - 1))
            pos = end
        elif text.startswith("<![CDATA[", pos):
            pos = _skip(text, pos, "<![CDATA[", "]]>")
        elif text.startswith("<?", pos):
            pos = _skip(text, pos, "<?", "?>")
        elif text.startswith("<!", pos):
            pos = _skip_doctype(text, pos)
        elif text.startswith("</", pos):
            m = _END.match(text, pos)
            if m is None or not stack or elements[stack[-1]]["tag"] != m.group(1):
                raise XMLTextError(line_of(text, pos), "end tag does not match its start tag")
            elements[stack.pop()]["end"] = m.end()
            pos = m.end()
        else:
            m = _START.match(text, pos)
            if m is None:
                raise XMLTextError(line_of(text, pos), "cannot read this start tag")
            attrs = tuple(
                Attribute(a.group(1), a.group(2) if a.group(2) is not None else a.group(3),
                          a.start(2) if a.group(2) is not None else a.start(3),
                          a.end(2) if a.group(2) is not None else a.end(3),
                          '"' if a.group(2) is not None else "'")
                for a in _ATTR.finditer(text, m.start(2), m.end(2))
            )
            closing = m.group(3) == "/"
            elements.append(dict(tag=m.group(1), start=pos, start_tag_end=m.end(), attrs_end=m.end(2),
                                 end=m.end() if closing else -1, attributes=attrs, depth=len(stack),
                                 self_closing=closing))
            if not closing:
                stack.append(len(elements) - 1)
            pos = m.end()
    if stack:
        raise XMLTextError(line_of(text, elements[stack[-1]]["start"]), "element not closed")
    return [ElementSpan(**e) for e in elements], comments


def match_elements(text: str, tree: etree._ElementTree, spans: list[ElementSpan]) -> dict:
    """Map each element of ``tree`` (parsed from ``text``) to its span.

    Raises:
        XMLTextError: the scanned tags are not the parsed elements.
    """
    elements = [e for e in tree.getroot().iter() if isinstance(e.tag, str)]
    if len(elements) != len(spans):
        raise XMLTextError(None, f"{len(spans)} start tags in the text, {len(elements)} elements parsed")
    newlines = [i for i, c in enumerate(text) if c == "\n"]
    out = {}
    for el, span in zip(elements, spans):
        first = bisect.bisect_left(newlines, span.start) + 1
        last = bisect.bisect_left(newlines, span.start_tag_end - 1) + 1
        line_ok = first <= el.sourceline <= last or el.sourceline >= _LINE_CAP
        if etree.QName(el).localname != span.tag.rsplit(":", 1)[-1] or not line_ok:
            raise XMLTextError(first, f"start tag <{span.tag}> is not the parsed element <{el.tag}>")
        out[el] = span
    return out


def line_prefix(text: str, offset: int) -> str:
    """What precedes ``offset`` on its line."""
    return text[text.rfind("\n", 0, offset) + 1:offset]


def whole_lines(text: str, start: int, end: int) -> tuple[int, int]:
    """``[start, end)`` grown to whole lines if nothing else is on them."""
    line_start = start - len(line_prefix(text, start))
    line_end = text.find("\n", end)
    line_end = len(text) if line_end < 0 else line_end + 1
    if text[line_start:start].strip() or text[end:line_end].strip():
        return start, end
    return line_start, line_end


def apply_edits(text: str, edits: list[tuple[int, int, str]]) -> str:
    """``text`` with each ``(start, end, replacement)`` made (offsets into
    ``text``, end exclusive); inserts at one offset keep their list order.

    Raises:
        XMLTextError: two edits overlap.
    """
    out, pos = [], 0
    for start, end, new_text in sorted(edits, key=lambda e: e[0]):
        if start < pos:
            raise XMLTextError(line_of(text, start), "overlapping edits")
        out += [text[pos:start], new_text]
        pos = end
    return "".join(out) + text[pos:]


def same_document(a: etree._ElementTree, b: etree._ElementTree) -> str | None:
    """The first difference between two documents (whitespace-only text aside), or ``None``."""
    def nodes(tree):
        root = tree.getroot()
        return [*reversed(list(root.itersiblings(preceding=True))), root, *root.itersiblings()]

    def diff(x, y, where):
        if type(x) is not type(y) or x.tag != y.tag:
            return f"{where}: <{x.tag}> against <{y.tag}>"
        if isinstance(x, (etree._Comment, etree._ProcessingInstruction)):
            same = x.text == y.text and getattr(x, "target", None) == getattr(y, "target", None)
            return None if same else f"{where}: comment or instruction text"
        if list(x.attrib.items()) != list(y.attrib.items()):
            return f"{where}/{x.tag}: attributes {dict(x.attrib)} against {dict(y.attrib)}"
        if (x.text or "").strip() != (y.text or "").strip() or (x.tail or "").strip() != (y.tail or "").strip():
            return f"{where}/{x.tag}: text"
        if len(x) != len(y):
            return f"{where}/{x.tag}: {len(x)} children against {len(y)}"
        for i, (cx, cy) in enumerate(zip(x, y)):
            d = diff(cx, cy, f"{where}/{x.tag}[{i}]")
            if d:
                return d
        return None

    na, nb = nodes(a), nodes(b)
    if len(na) != len(nb):
        return f"{len(na)} document-level nodes against {len(nb)}"
    for x, y in zip(na, nb):
        d = diff(x, y, "")
        if d:
            return d
    return None
