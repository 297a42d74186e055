"""Fixed regression examples for parameter mappings (SSM), the SSD's Units and the SSM member's
extraction, each made here from a valid file (no stored binaries). Each gives the SSP layer's
own error naming the file, the line or member and what is wrong; never a library's exception.

(The non-finite values of a live run are the cases of tests/cosim/test_non_finite.py: they need
the stub FMUs.)
"""

from __future__ import annotations

import math
import time
import zipfile

import pytest
from fuzz_inputs import deflate, raw_zip, valid_ssm_bytes, zero_deflate

from sins_fmu.exceptions import SspError
from sins_fmu.ssp import Parameter, extract_ssp, read_system_structure
from sins_fmu.ssp.ssm import MappingEntry, Transformation, map_names, parse_mapping, transform
from sins_fmu.ssp.sspxml import parse_xml
from sins_fmu.ssp.units import convert

SSD_HEAD = ('<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
            'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="s">'
            '<ssd:System name="s"><ssd:Elements><ssd:Component name="Imu" source="resources/Imu.fmu">')
SSV = ('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
       'SystemStructureParameterValues" xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
       'version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="drift"><ssv:Real value="0.01" '
       'unit="dph"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>')
DPH = math.pi / 180.0 / 3600.0


def _ssd(mapping: str = "", units: str = "") -> str:
    u = f"<ssd:Units>{units}</ssd:Units>" if units else ""
    return (SSD_HEAD + '<ssd:ParameterBindings><ssd:ParameterBinding source="resources/p.ssv">'
            f"{mapping}</ssd:ParameterBinding></ssd:ParameterBindings></ssd:Component></ssd:Elements>"
            f"</ssd:System>{u}</ssd:SystemStructureDescription>")


def _parse(text: str):
    return parse_mapping(parse_xml(text.encode(), "m.ssm"), "m.ssm")


def _folder(tmp_path, ssd: str, ssm: bytes | None = None):
    (tmp_path / "resources").mkdir(exist_ok=True)
    (tmp_path / "resources" / "p.ssv").write_text(SSV)
    if ssm is not None:
        (tmp_path / "resources" / "m.ssm").write_bytes(ssm)
    (tmp_path / "SystemStructure.ssd").write_text(ssd)
    return tmp_path / "SystemStructure.ssd"


def test_valid_mapping_parses_with_entry_lines():
    entries = _parse(valid_ssm_bytes().decode())
    assert [(e.source, e.target) for e in entries][:2] == [("drift", "gyro_bias_x_radps"),
                                                         ("drift", "gyro_bias_y_radps")]
    assert entries[1].transformation == Transformation("linear", 2.0, 1e-7)
    assert entries[2].suppress_unit_conversion and dict(entries[3].transformation.table) == {1: 11, 7: 42}
    assert "line 3: mapping entry 'drift' -> 'gyro_bias_x_radps'" in entries[0].where


@pytest.mark.parametrize("edit, words", [
    # an entity reference left in the mapping (never expanded)
    (lambda t: t.replace('<ssm:MappingEntry source="raw"', '&e;<ssm:MappingEntry source="raw"', 1),
     ["m.ssm", "line", "entity reference &e;"]),
    # xs:double takes NaN and INF: the schema passes them, the reader does not
    (lambda t: t.replace('factor="2.0"', 'factor="NaN"'), ["line 4", "'drift' -> 'gyro_bias_y_radps'",
                                                          "not finite numbers"]),
    (lambda t: t.replace('factor="1e-6"', 'factor="-INF"'), ["'raw' -> 'gyro_bias_z_radps'", "not finite"]),
    # one table source with two targets
    (lambda t: t.replace('<ssc:MapEntry source="7" target="42"/>',
                         '<ssc:MapEntry source="7" target="42"/><ssc:MapEntry source="7" target="43"/>'),
     ["MapEntry source '7' appears twice"]),
    # a table value that is not of the table's type
    (lambda t: t.replace('source="7" target="42"', 'source="7" target="4.2"'), ["m.ssm"]),
    # an SSV where an SSM is expected
    (lambda t: SSV, ["m.ssm", "expected ssm:ParameterMapping"]),
    # the transformation SSP 1.0 does not have
    (lambda t: t.replace('<ssc:LinearTransformation factor="2.0" offset="1e-7"/>', "<ssc:UnitConversion/>"),
     ["m.ssm", "SystemStructureParameterMapping.xsd", "UnitConversion"]),
])
def test_bad_mappings(edit, words):
    text = edit(valid_ssm_bytes().decode())
    if text.startswith("<?xml"):
        text = text.split("?>", 1)[1]
    if "&e;" in text:
        text = '<!DOCTYPE r [<!ENTITY e SYSTEM "file:///etc/passwd">]>' + text
    with pytest.raises(SspError) as e:
        _parse(text)
    for w in words:
        assert w in str(e.value), str(e.value)


def test_mapping_source_missing_and_value_without_table_entry():
    entries = _parse(valid_ssm_bytes().decode())
    with pytest.raises(SspError, match=r"'mech' -> 'algorithm': source 'mech' is not in the parameter set"):
        map_names({"drift": Parameter("drift", "Real", 1.0)}, entries[-1:])
    with pytest.raises(ValueError, match=r"value 'ek' has no MapEntry \(sources: 'quat'\)"):
        transform(entries[-1], Parameter("mech", "String", "ek"), "String", "", {}, ())
    huge = MappingEntry("a", "b", False, Transformation("linear", 1e300, 0.0), "x")
    with pytest.raises(ValueError, match="not finite"):
        transform(huge, Parameter("a", "Real", 1e10), "Real", "", {}, ())


def test_a_unit_of_the_ssds_units_reaches_the_binding(tmp_path):
    unit = f'<ssc:Unit name="dph"><ssc:BaseUnit rad="1" s="-1" factor="{DPH!r}"/></ssc:Unit>'
    s = read_system_structure(_folder(tmp_path, _ssd(units=unit)))
    b = s.components["Imu"].bindings[0]
    assert convert(0.01, "dph", "rad/s", b.units) == pytest.approx(0.01 * DPH, rel=1e-15)
    s = read_system_structure(_folder(tmp_path, _ssd()))
    with pytest.raises(ValueError, match=r"unit 'dph' is not defined \(no ssc:Unit in the SSV or its SSD.*'rad/s'"):
        convert(0.01, "dph", "rad/s", s.components["Imu"].bindings[0].units)


@pytest.mark.parametrize("mapping, words", [
    ('<ssd:ParameterMapping source="resources/nope.ssm"/>', ["'resources/nope.ssm' does not exist"]),
    ('<ssd:ParameterMapping source="../m.ssm"/>', ["leaves the SSP folder"]),
    ('<ssd:ParameterMapping source="resources/m.ssm" sourceBase="component"/>', ["sourceBase='component'"]),
    ('<ssd:ParameterMapping type="text/csv" source="resources/m.ssm"/>', ["unsupported type 'text/csv'"]),
    ("<ssd:ParameterMapping><a/><b/></ssd:ParameterMapping>", ["holds one ssm:ParameterMapping (found 2"]),
])
def test_bad_parameter_mapping_references(tmp_path, mapping, words):
    with pytest.raises(SspError) as e:
        read_system_structure(_folder(tmp_path, _ssd(mapping), valid_ssm_bytes()))
    for w in words:
        assert w in str(e.value), str(e.value)


def test_the_ssm_member_is_extracted_under_the_same_limits(tmp_path):
    ssd = _ssd('<ssd:ParameterMapping source="resources/m.ssm"/>').encode()
    ok = tmp_path / "ok.ssp"
    with zipfile.ZipFile(ok, "w") as z:
        for n, data in (("SystemStructure.ssd", ssd), ("resources/Imu.fmu", b"fmu"),
                        ("resources/p.ssv", SSV.encode()), ("resources/m.ssm", valid_ssm_bytes()),
                        ("resources/unused.ssm", valid_ssm_bytes())):
            z.writestr(n, data)
    out = extract_ssp(ok, dest=tmp_path / "x")
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()) == [
        "SystemStructure.ssd", "resources/Imu.fmu", "resources/m.ssm", "resources/p.ssv"]
    # the referenced SSM a 1 GiB zip bomb (~1 MB): refused before it is decompressed
    bomb = tmp_path / "bomb.ssp"
    raw_zip(bomb, [("SystemStructure.ssd", *deflate(ssd)), ("resources/Imu.fmu", *deflate(b"fmu")),
                    ("resources/p.ssv", *deflate(SSV.encode())), ("resources/m.ssm", *zero_deflate(b"<", 64))])
    t = time.perf_counter()
    with pytest.raises(SspError, match=r"bomb.ssp: member 'resources/m.ssm' (declares|expands)"):
        extract_ssp(bomb, dest=tmp_path / "y")
    assert time.perf_counter() - t < 1.0
    assert not (tmp_path / "y" / "resources" / "m.ssm").exists()
