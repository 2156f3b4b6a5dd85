"""TraX: any registered tracker served to vot-toolkit or another TraX client (``stt-bench serve``)."""
