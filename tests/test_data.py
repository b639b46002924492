"""Loading, validating and writing contact-area CSVs (jaxspread/inference/data.py)."""

import numpy as np
import pytest

from jaxspread.inference.data import (MAX_PLAUSIBLE_AREA_UM2, Curve, CurveSet, DataError, Skipped, load_curves,
                                      write_curves)

HEADER = "cell_id,ligand_density_per_um2,time_s,contact_area_um2\n"


def _write(tmp_path, text, name="curves.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _expect_error(path, *fragments):
    """Loading `path` raises one DataError whose message names the file and every fragment."""
    with pytest.raises(DataError) as info:
        load_curves(path)
    message = str(info.value)
    assert str(path) in message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    return message


GOOD = (
    "# RICM export, areas in µm²\n"
    "cell_id,ligand_density_per_um2,time_s,contact_area_um2,frame\n"
    "a,30,0,0.0,1\n"
    "a,30,2,5.5,2\n"
    "\n"
    "b,3000,0.5,1.0,1\n"
    "a,30,4,20.25,3\n"
    "b,3000,1.5,8.0,2\n"
    "c,30,0,0,1\n"
    "c,30,1,3,2\n"
)


def test_good_file_contents_helpers_and_skipped_lines(tmp_path):
    cs = load_curves(_write(tmp_path, GOOD))
    assert [c.cell_id for c in cs] == ["a", "b", "c"]
    assert cs.n_cells == 3
    a = cs.curves[0]
    # rows of one cell need not be contiguous in the file
    np.testing.assert_array_equal(a.t, [0.0, 2.0, 4.0])
    np.testing.assert_array_equal(a.area, [0.0, 5.5, 20.25])
    assert a.density == 30.0
    assert a.extra == {"frame": ("1", "2", "3")}
    np.testing.assert_array_equal(cs.densities, [30.0, 3000.0])
    assert [c.cell_id for c in cs.by_density(30.0)] == ["a", "c"]
    with pytest.raises(ValueError, match="no cells at density"):
        cs.by_density(31.0)
    # the comment (line 1) and the blank line (line 5) are reported, with their line numbers
    assert cs.skipped == (Skipped(1, "comment line"), Skipped(5, "blank line"))


def test_padded_arrays(tmp_path):
    p = load_curves(_write(tmp_path, GOOD)).padded()
    assert p.t.shape == p.area.shape == p.mask.shape == (3, 3)
    np.testing.assert_array_equal(p.mask, [[1, 1, 1], [1, 1, 0], [1, 1, 0]])
    np.testing.assert_array_equal(p.density, [30.0, 3000.0, 30.0])
    # padding repeats the last observation: finite, and t stays non-decreasing
    np.testing.assert_array_equal(p.t[1], [0.5, 1.5, 1.5])
    np.testing.assert_array_equal(p.area[1], [1.0, 8.0, 8.0])


def test_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(3)
    curves = (
        # ids that would break a naive writer: a comment marker and a comma
        Curve("#3", 1234.5678, np.sort(rng.uniform(0, 200, 7)), rng.uniform(0, 300, 7),
              extra={"note": tuple("abcdefg")}),
        Curve("x,y", 1 / 3, [0.1, 0.2], [1e-17, 299.99999999999994]),
    )
    original = CurveSet(curves)
    path = tmp_path / "out.csv"
    write_curves(path, original)
    loaded = load_curves(path)
    assert loaded.skipped == ()
    assert [c.cell_id for c in loaded] == ["#3", "x,y"]
    for c0, c1 in zip(original, loaded):
        assert c1.density == c0.density
        np.testing.assert_array_equal(c1.t, c0.t)
        np.testing.assert_array_equal(c1.area, c0.area)
    assert loaded.curves[0].extra == {"note": tuple("abcdefg")}
    # a cell without the extra column gets empty strings
    assert loaded.curves[1].extra == {"note": ("", "")}


def test_data_error_is_a_value_error():
    assert issubclass(DataError, ValueError)


def test_missing_file(tmp_path):
    _expect_error(tmp_path / "nope.csv", "file not found")


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n\n"])
def test_empty_file(tmp_path, text):
    _expect_error(_write(tmp_path, text), "empty file")


def test_header_without_data(tmp_path):
    _expect_error(_write(tmp_path, HEADER), "no data rows")


def test_missing_column_is_named(tmp_path):
    text = "cell_id,ligand_density_per_um2,time_s,contact_area_px\na,30,0,1\n"
    _expect_error(_write(tmp_path, text), "row 1", "missing required column 'contact_area_um2'",
                  "'contact_area_px'")


def test_wrong_number_of_fields(tmp_path):
    _expect_error(_write(tmp_path, HEADER + "a,30,0,1\na,30,1\n"), "row 3",
                  "expected 4 fields", "found 3")


# (data lines after HEADER, fragments the message must contain); data start on line 2
BAD_VALUES = {
    "non-numeric": ("a,30,0,1\na,30,1,abc\n",
                    ["row 3", "non-numeric value 'abc'", "'contact_area_um2'"]),
    "nan": ("a,30,0,1\na,30,NaN,2\n", ["row 3", "non-finite value 'NaN'", "'time_s'"]),
    "inf": ("a,inf,0,1\na,30,1,2\n",
            ["row 2", "non-finite value 'inf'", "'ligand_density_per_um2'"]),
    "empty value": ("a,30,0,1\na,30,,2\n", ["row 3", "empty value", "'time_s'"]),
    "empty cell id": ("a,30,0,1\n,30,1,2\n", ["row 3", "empty value", "'cell_id'"]),
    "negative area": ("a,30,0,1\na,30,1,-0.5\n",
                      ["row 3", "negative contact area -0.5", "'contact_area_um2'"]),
    "negative density": ("a,-30,0,1\na,-30,1,2\n", ["row 2", "negative ligand density"]),
    "pixels": ("a,30,0,0\na,30,1,15000\n",
               ["row 3", "15000", "looks like pixels? expected µm²"]),
    "time decreasing": ("a,30,0,1\nb,30,0,1\na,30,5,2\nb,30,1,2\na,30,4,3\n",
                        ["row 6", "cell 'a'", "time not strictly increasing", "rows 4 and 6"]),
    "duplicate time": ("a,30,0,1\na,30,1,2\na,30,1,3\n",
                       ["row 4", "cell 'a'", "duplicate time 1.0", "rows 3 and 4"]),
    "density changes": ("a,30,0,1\na,30,1,2\na,300,2,3\n",
                        ["row 4", "cell 'a'", "density changes from 30.0 (row 2) to 300.0"]),
    "single point": ("a,30,0,1\nb,30,0,1\na,30,1,2\n",
                     ["row 3", "cell 'b'", "single point"]),
}


@pytest.mark.parametrize("case", sorted(BAD_VALUES))
def test_bad_values_name_row_column_and_problem(tmp_path, case):
    rows, fragments = BAD_VALUES[case]
    message = _expect_error(_write(tmp_path, HEADER + rows), *fragments)
    assert "\n" not in message  # one message, not a traceback or a list


def test_row_numbers_are_file_line_numbers(tmp_path):
    # comments and blank lines before and between data still count as lines
    text = "# comment\n\n" + HEADER + "a,30,0,1\n# note\na,30,1,x\n"
    _expect_error(_write(tmp_path, text), "row 6", "'x'")


def test_pixel_threshold_is_inclusive_of_plausible_areas(tmp_path):
    text = HEADER + f"a,30,0,1\na,30,1,{MAX_PLAUSIBLE_AREA_UM2}\n"
    assert load_curves(_write(tmp_path, text)).curves[0].area[-1] == MAX_PLAUSIBLE_AREA_UM2


SIGMA_HEADER = "cell_id,ligand_density_per_um2,time_s,contact_area_um2,sigma_um2\n"


def test_sigma_column_gives_each_frame_its_own_uncertainty(tmp_path):
    data = load_curves(_write(tmp_path, SIGMA_HEADER + "a,30,0,1,0.5\na,30,2,5,\nb,30,0,2,1e-3\nb,30,1,3,4\n"))
    a, b = data.curves
    assert a.sigma[0] == 0.5 and np.isnan(a.sigma[1])  # empty: the error model's σ
    assert list(b.sigma) == [1e-3, 4.0]
    assert data.has_sigma and data.curves[0].extra == {}  # not an extra column
    padded = data.padded_sigma()
    assert padded.shape == (2, 2) and padded[1, 1] == 4.0 and np.isnan(padded[0, 1])
    assert not load_curves(_write(tmp_path, HEADER + "a,30,0,1\na,30,1,2\n", "plain.csv")).has_sigma


def test_sigma_column_round_trips(tmp_path):
    t = np.array([0.0, 1.0, 2.0])
    data = CurveSet((Curve("a", 30.0, t, [1.0, 2.0, 3.0], sigma=[0.1, np.nan, 0.3]),
                     Curve("b", 300.0, t, [1.0, 2.0, 3.0])))
    write_curves(tmp_path / "s.csv", data)
    back = load_curves(tmp_path / "s.csv")
    assert back.curves[0].sigma[[0, 2]].tolist() == [0.1, 0.3] and np.isnan(back.curves[0].sigma[1])
    assert np.all(np.isnan(back.curves[1].sigma))


@pytest.mark.parametrize("value, fragment", [("0", "non-positive uncertainty 0.0"),
                                             ("-1", "non-positive uncertainty -1.0"),
                                             ("inf", "non-finite value 'inf'"),
                                             ("nan", "non-finite value 'nan'"),
                                             ("abc", "non-numeric value 'abc'")])
def test_bad_sigma_names_the_row(tmp_path, value, fragment):
    message = _expect_error(_write(tmp_path, SIGMA_HEADER + f"a,30,0,1,1\na,30,1,2,{value}\n"),
                            "row 3", fragment, "'sigma_um2'")
    assert "\n" not in message


def test_curve_rejects_a_bad_sigma():
    with pytest.raises(ValueError, match="sigma must be positive and finite"):
        Curve("a", 30.0, [0.0, 1.0], [1.0, 2.0], sigma=[1.0, 0.0])
