"""The artifact store: workspaces, immutable content-hashed artifacts, staging and unit commits
(``workspace``), and the optional MLflow record of a built artifact (``tracking``)."""
