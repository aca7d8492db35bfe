"""What a person reads: Rerun recordings and their blueprint, drawing hands, the tables and plots of the reports."""
