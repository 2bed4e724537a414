"""The application: the `contractile` command and what it runs (sweeps, the reference build, the
report, the trade study, the paper figures), on top of every other layer."""
