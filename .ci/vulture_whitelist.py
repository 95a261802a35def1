"""Names vulture (.ci/run) reports as unused that are used: commands registered by decorator, fields of
records and results, the public API (to_pandas, properties), a function run in a child process by
name, and the foundation of the interactive reports. Each group says why; dead code is removed, not
listed here."""

# typer commands: registered with @app.command / app.command()(...)
_main  # lugretool/cli/app.py:64
dynamic  # lugretool/cli/identify.py:206
greybox  # lugretool/cli/identify.py:248
recover  # lugretool/cli/logs.py:59
init  # lugretool/cli/params.py:28

# enum members, record fields (parameter-file keys) and result fields: data, read by users and reports
PROJECTION  # lugretool/control.py:35
samples_positive  # lugretool/identify/levels.py:27
samples_negative  # lugretool/identify/levels.py:28
friction_data  # lugretool/identify/mapfit.py:65
acceleration_rms  # lugretool/identify/plateau.py:33
_.writeable  # lugretool/logs/benchlog.py:86
_.writeable  # lugretool/logs/benchlog.py:88
channel_id  # lugretool/logs/mcap/scanned.py:33
sequence  # lugretool/logs/mcap/scanned.py:35
publish_time  # lugretool/logs/mcap/scanned.py:37
half_span_voltage  # lugretool/params/records.py:159
rmse  # lugretool/scores.py:98
nrmse  # lugretool/scores.py:99
fit_percent  # lugretool/scores.py:100

# public API of the results and logs (to_pandas, properties) and of lugretool.scores
_.duration_s  # lugretool/logs/benchlog.py:122
_.signal_units  # lugretool/logs/benchlog.py:126
_.to_pandas  # lugretool/logs/benchlog.py:144
_.to_pandas  # lugretool/replay/statistics.py:45
rmse  # lugretool/scores.py:60
nrmse  # lugretool/scores.py:66
fit_percent  # lugretool/scores.py:73
_.to_pandas  # lugretool/sim/run.py:62
_.to_pandas  # lugretool/validate/__init__.py:124

# run by name: in the second compile process (sim/compile.py) and as the solve_ivp reference of the tests and benchmarks
compile_second  # lugretool/sim/compile.py
reference_trajectory  # lugretool/sim/reference.py:23

# the interactive report pages (lugretool.report.interactive), the foundation the next reports build on
_.decimated  # lugretool/report/decimate.py:128
InteractivePage  # lugretool/report/interactive.py:174
_.time_panels  # lugretool/report/interactive.py:211
_.xy_panel  # lugretool/report/interactive.py:261

# equal to sweep.spec.setup_for for every run: the tests hold the per-group build to it
_.setups  # lugretool/sweep/runs.py:257

# PEP 562: the lazy public names of lugretool and lugretool.report
__getattr__  # lugretool/__init__.py, lugretool/report/__init__.py
__dir__  # lugretool/__init__.py

# typer reads these of each parameter when it draws the help (lugretool/cli/usage.py sets them per instance)
_._usage_display_name  # lugretool/cli/usage.py:55
_._rich_display_name  # lugretool/cli/usage.py:56
_.help  # lugretool/cli/usage.py:75
