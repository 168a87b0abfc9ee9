from lashgen.cli import main


def test_edit_refuses_bad_options_before_serving(tmp_path, capsys):
    assert main(["edit", "--no-browser", "--no-preview", "--port", "70000"]) == 2
    assert "--port" in capsys.readouterr().err
    bad = tmp_path / "p.json"
    bad.write_text('{"version": 3}')
    assert main(["edit", "--no-browser", "--no-preview", "--params", str(bad)]) == 2
    assert "version" in capsys.readouterr().err
