"""The project's own FMUs: built from C sources in fmus/ on first use, cached under build/fmus."""
