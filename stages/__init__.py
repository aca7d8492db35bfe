"""Pipeline stages, one thin runner each, in the order of the data: read the inputs, call
geocage, write the artefact and its recording."""
