"""`.prim` files: round trips over the whole corpus, validation, and bad input."""

import json

import numpy as np
import pytest

import prim
from conftest import cli_json, run_cli


def valid_files(corpus):
    files = sorted((corpus / "valid").glob("*.prim")) + sorted((corpus / "valid").glob("*.prim.json"))
    assert len(files) >= 28, "corpus/valid holds the golden files"
    return files


def test_read_write_round_trip_is_byte_identical(corpus, tmp_path):
    for path in valid_files(corpus):
        model = prim.read(path)
        data = path.read_bytes()
        if path.name.endswith(".prim.json"):
            assert prim.read(data) == model
            assert model.to_json().encode() == data, path
        else:
            assert model.to_bytes() == data, path
            assert prim.read(data) == model
        out = tmp_path / path.name
        model.write(out)
        assert out.read_bytes() == data, path


def test_binary_and_json_forms_agree(corpus):
    for path in sorted((corpus / "valid").glob("*.prim")):
        text = path.with_name(path.name + ".json")
        assert prim.read(path) == prim.read(text), path
        assert prim.read(text.read_bytes()).to_bytes() == path.read_bytes(), path


def test_structured_array_round_trip(corpus):
    for path in valid_files(corpus):
        model = prim.read(path)
        arr = model.primitives
        assert arr.dtype == prim.PRIMITIVE_DTYPE
        assert arr.dtype.itemsize == 46
        assert len(arr) == len(model)
        again = prim.Model.from_arrays(arr, names=model.names, metadata=model.metadata, records=model.records)
        assert again == model, path
        split = prim.Model.from_arrays(
            arr["type"], arr["size"], arr["eps"], arr["translation"], arr["rotation"], negative=arr["negative"],
            names=model.names, metadata=model.metadata, records=model.records,
        )
        assert split.to_bytes() == model.to_bytes(), path


def test_negative_flags_are_the_subt_chunk(corpus):
    # spec §7.5: the bowl is a half ball minus a ball and a box (SUBT chunk, version 1.1).
    bowl = prim.read(corpus / "valid" / "subtract-bowl.prim")
    flags = bowl.primitives["negative"]
    assert flags.dtype == np.bool_ and flags.any() and not flags.all()
    assert not prim.read(corpus / "valid" / "all-types.prim").primitives["negative"].any()
    arr = bowl.primitives
    positive = prim.Model.from_arrays(arr[["type", "size", "eps", "translation", "rotation"]])
    assert not positive.primitives["negative"].any()
    # Without the roles the file is a plain union: another file, version 1.0.
    assert positive.to_bytes() != bowl.to_bytes()
    assert positive.to_bytes()[10:12] == bytes([0, 0]) and bowl.to_bytes()[10:12] == bytes([1, 0])
    with pytest.raises(prim.ParameterError) as info:
        prim.Model.from_arrays(arr, negative=[True])
    assert info.value.name == "primitives"
    # The roles survive every storage, the JSON form included.
    for records in ("plain", "deflate", "f16", "quantized"):
        again = prim.read(bowl.to_bytes(records=records))
        assert np.array_equal(again.primitives["negative"], flags), records
    assert np.array_equal(prim.read(bowl.to_json().encode()).primitives["negative"], flags)


def test_primitives_match_the_cli_info(corpus):
    path = corpus / "valid" / "all-types.prim"
    model = prim.read(path)
    info = cli_json("info", path)
    counts = np.bincount(model.primitives["type"], minlength=10)
    per_type = {prim.TYPE_NAMES[c]: int(n) for c, n in enumerate(counts) if n}
    assert info["primitive_count"] == len(model)
    assert per_type == {k: v for k, v in info["counts"].items() if v}
    lo, hi = model.bounding_box()
    assert np.allclose(lo, info["bounding_box"]["min"], rtol=0, atol=1e-12)
    assert np.allclose(hi, info["bounding_box"]["max"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("records", ["plain", "deflate", "f16", "quantized"])
def test_write_records_matches_cli_convert(corpus, tmp_path, records):
    src = corpus / "valid" / "all-types.prim"
    ours = tmp_path / "ours.prim"
    prim.read(src).write(ours, records=records)
    theirs = tmp_path / "theirs.prim"
    run_cli("convert", src, theirs, "--records", records)
    assert ours.read_bytes() == theirs.read_bytes()
    assert prim.read(ours).records == records


def test_validate_equals_cli_findings(corpus):
    files = sorted((corpus / "invalid").glob("*.prim")) + sorted((corpus / "valid").glob("*.prim"))
    proc = run_cli("validate", "--json", *files, check=False)
    assert proc.returncode == 1
    cli = {f["path"]: f["findings"] for f in json.loads(proc.stdout)["files"]}
    for path in files:
        ours = prim.validate(path)
        assert ours == cli[str(path)], path
        if "invalid" in path.parts:
            assert ours, f"{path} must have a finding"


def test_invalid_file_raises_with_the_cli_message(corpus):
    path = corpus / "invalid" / "s8_11-negative-size.prim"
    with pytest.raises(prim.ValidationError) as info:
        prim.read(path)
    err = info.value
    assert isinstance(err, prim.PrimError)
    assert err.kind == "validation"
    assert err.section == "§8.11"
    assert err.position["byte"] == 73 and err.position["record"] == 0
    assert err.findings[0]["message"] == "semi-axis -0.5 is not positive"
    # `prim info` prints the same error text, after its context line.
    proc = run_cli("info", path, check=False)
    assert proc.returncode == 2
    assert str(err) in proc.stderr


def test_format_errors_carry_their_byte(corpus):
    with pytest.raises(prim.FormatError) as info:
        prim.read((corpus / "valid" / "all-types.prim").read_bytes()[:30])
    assert info.value.kind == "format"
    assert info.value.position is not None and "byte" in info.value.position


def test_truncated_bytes_raise_prim_errors(corpus):
    data = (corpus / "valid" / "all-types-metadata-compressed.prim").read_bytes()
    for cut in range(0, len(data), 7):
        with pytest.raises(prim.PrimError):
            prim.read(data[:cut])


def test_error_kinds(corpus, tmp_path):
    with pytest.raises(prim.IoError):
        prim.read(tmp_path / "missing.prim")
    with pytest.raises(prim.UnsupportedError):
        prim.read(tmp_path / "model.obj")
    with pytest.raises(prim.UnsupportedError):
        prim.read(corpus / "invalid" / "s8_4-major-2.prim")
    with pytest.raises(prim.ParameterError) as info:
        prim.read(corpus / "valid" / "all-types.prim").to_bytes(records="zip")
    assert info.value.name == "records"
    with pytest.raises(TypeError):
        prim.read(12)


def test_from_arrays_reports_every_bad_record():
    size = np.array([[1, 1, 1], [-1, 1, 1], [1, 1, 1], [1, 0, 1]], dtype=np.float32)
    n = len(size)
    with pytest.raises(prim.ValidationError) as info:
        prim.Model.from_arrays(np.ones(n), size, np.full((n, 2), 0.1), np.zeros((n, 3)), np.zeros((n, 3)))
    records = [f["position"]["record"] for f in info.value.findings]
    assert records == [1, 3]
    assert {f["section"] for f in info.value.findings} == {"§8.11"}
    with pytest.raises(prim.ValidationError):
        prim.Model.from_arrays([300], [[1, 1, 1]], [[1, 1]], [[0, 0, 0]], [[0, 0, 0]])
    with pytest.raises(prim.ParameterError):
        prim.Model.from_arrays([1, 1], [[1, 1, 1]], [[1, 1]], [[0, 0, 0]], [[0, 0, 0]])
    with pytest.raises(prim.ParameterError) as info:
        prim.Model.from_arrays([1], [[1, 1, 1]], [[0.1, 0.1]], [[0, 0, 0]], [[0, 0, 0]], metadata={"Bad Key": "x"})
    assert "§8.16" in str(info.value)


def test_metadata_and_names(corpus):
    model = prim.read(corpus / "valid" / "metadata.prim")
    assert model.metadata, "metadata.prim has metadata"
    assert list(model.metadata) == sorted(model.metadata)
    assert len(model.names) == len(model)
    assert "primitive" in repr(model)
