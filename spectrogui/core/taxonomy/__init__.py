"""The class taxonomy: the shipped classes and the technician's edits of them."""
