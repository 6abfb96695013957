"""Survey: the workflow's stages over batches of targets, the catalogues and their figures."""
