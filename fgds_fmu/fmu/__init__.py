"""FMI 2.0 co-simulation FMUs: the pythonfmu controller wrapper (controller_slave.py,
controller_build.py) and the native C FMUs with their shared FMI layer and builder
(native/, build.py)."""
