"""The XML text scanner of the minimal-diff URDF writer: each element where lxml finds it."""

from __future__ import annotations

import pytest
from lxml import etree


def test_scanner_finds_each_element_where_lxml_does():
    """Tags inside comments, CDATA, instructions and the DOCTYPE are not elements;
    '>' inside attribute values does not end a tag."""
    from pincal.exports.xmltext import apply_edits, match_elements, scan

    text = ("<?xml version='1.0'?>\n<!DOCTYPE robot [ <!ELEMENT robot ANY> ]>\n<?pi <fake/> ?>\n"
            "<robot name='r>'>\n  <!-- <origin xyz=\"1 2 3\"/> -->\n"
            "  <a x=\"1\"\n     y='2'><![CDATA[<origin/>]]></a>\n"
            "  <b\n  />\n</robot>")
    tree = etree.ElementTree(etree.fromstring(text.encode(), etree.XMLParser(resolve_entities=False)))
    spans, comments = scan(text)
    where = match_elements(text, tree, spans)
    assert [s.tag for s in spans] == ["robot", "a", "b"] and [c.text for c in comments] == [' <origin xyz="1 2 3"/> ']
    a = where[tree.getroot()[1]]
    assert a.tag == "a" and [(x.name, x.value, x.quote) for x in a.attributes] == [("x", "1", '"'), ("y", "2", "'")]
    assert text[a.start:a.end].endswith("</a>") and where[tree.getroot()].attribute("name").value == "r>"
    edited = apply_edits(text, [(a.attributes[1].value_start, a.attributes[1].value_end, "5"),
                                (a.attrs_end, a.attrs_end, " z='6'")])
    assert etree.fromstring(edited.encode()).find("a").attrib == {"x": "1", "y": "5", "z": "6"}
    # A scanned text that is not the parsed tree is refused.
    other = etree.ElementTree(etree.fromstring(b"<robot><a/><c/></robot>"))
    with pytest.raises(ValueError, match="is not the parsed element"):
        match_elements(text, other, spans)
