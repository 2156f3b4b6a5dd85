"""TraX: any registered tracker served to vot-toolkit or another TraX client.

``stt-bench serve --tracker NAME`` or ``python -m stt_bench.trax --tracker NAME``.
"""
