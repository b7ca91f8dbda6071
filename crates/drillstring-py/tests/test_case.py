"""Cases: construction, the case file's dotted keys and units, and validation with the
program's messages."""

import pickle

import pytest

import drillstring as ds


def test_default_is_the_empty_case_file_and_round_trips_through_toml():
    case = ds.Case.default()
    assert case == ds.Case.from_toml("")
    assert ds.Case.from_toml(case.to_toml()) == case
    assert pickle.loads(pickle.dumps(case)) == case


def test_with_takes_unit_strings_and_numbers_in_si_units():
    case = ds.Case.default()
    in_kn = case.with_(**{"operation.weight_on_bit": "68 kN"})
    in_n = case.with_(**{"operation.weight_on_bit": 68000.0})
    assert in_kn == in_n
    assert in_kn != case
    assert ds.modes(in_kn).summary["weight_on_bit_n"] == 68000.0
    rpm = case.with_(**{"operation.top_speed": "60 rpm"})
    assert "60 rpm" in rpm.to_toml()
    # A Tucker–Wang coefficient and an indexed section, as the program's --set accepts them.
    assert case.with_(**{"bit_rock.tucker_wang.b1": 1.2}) != case
    assert case.with_(**{"string.section[1].elements": 10}) != case


def test_the_case_is_not_changed_by_with():
    case = ds.Case.default()
    text = case.to_toml()
    case.with_(**{"operation.weight_on_bit": "68 kN"})
    assert case.to_toml() == text


def program_message(cli, tmp_path, text):
    """What the program says about a case file (exit code 2), without its `error:` framing."""
    path = tmp_path / "case.toml"
    path.write_text(text)
    done = cli("modes", path, "--json", check=False)
    assert done.returncode == 2, done.stderr
    text = done.stderr.rstrip("\n").removeprefix("error: ")
    return path, text.replace("\n  caused by: ", ": ")


@pytest.mark.parametrize(
    "text, key",
    [
        ('[operation]\nweight_on_bt = "100 kN"\n', "weight_on_bt"),  # unknown key
        ('[operation]\nweight_on_bit = "100 kg"\n', "operation.weight_on_bit"),  # bad unit
        ("[operation]\nweight_on_bit = -5.0\n", "operation.weight_on_bit"),  # out of range
        ('[simulation]\nwindow = "300 s"\n', "simulation.window"),  # window above duration
    ],
)
def test_bad_case_files_raise_value_error_with_the_programs_message(cli, tmp_path, text, key):
    path, message = program_message(cli, tmp_path, text)
    with pytest.raises(ValueError) as raised:
        ds.Case.load(path)
    assert str(raised.value) == message
    assert key in str(raised.value)
    with pytest.raises(ValueError) as raised:
        ds.Case.from_toml(text)
    assert str(raised.value) == message


def test_a_case_file_that_is_not_toml_is_named_like_the_program_names_it(cli, tmp_path):
    path, message = program_message(cli, tmp_path, "[operation\nweight_on_bit = 1\n")
    assert message.startswith(f"in case file {path}: ")
    with pytest.raises(ValueError) as raised:
        ds.Case.load(path)
    assert str(raised.value).rstrip("\n") == message
    with pytest.raises(FileNotFoundError):
        ds.Case.load(tmp_path / "missing.toml")


@pytest.mark.parametrize(
    "key, value, named",
    [
        ("operation.weight_on_bt", "100 kN", "operation.weight_on_bit"),  # suggests the key
        ("operation.weight_on_bit", "100 kg", "operation.weight_on_bit"),
        ("operation.weight_on_bit", -5.0, "operation.weight_on_bit"),
        ("stochastic.samples", 0, "stochastic.samples"),
        ("string.section[7].elements", 3, "string.section"),
        ("operation.weight_on_bit", [1, 2], "operation.weight_on_bit"),
    ],
)
def test_bad_keys_and_values_raise_value_error_naming_the_key(key, value, named):
    with pytest.raises(ValueError, match=r"\S") as raised:
        ds.Case.default().with_(**{key: value})
    assert named in str(raised.value)


def test_with_reports_what_the_programs_set_reports(cli, tmp_path):
    done = cli("sweep", "--set", "operation.weight_on_bit=100 kg", "--out", tmp_path / "s", check=False)
    assert done.returncode == 2
    with pytest.raises(ValueError) as raised:
        ds.Case.default().with_(**{"operation.weight_on_bit": "100 kg"})
    assert str(raised.value) in done.stderr
