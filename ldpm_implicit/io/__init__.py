"""Reading case files and writing results (CSV, JSON, VTU through meshio, PNG)."""
