$schema: "http://json-schema.org/draft-07/schema#"
title: shearcell re-analysis of existing dumps
description: >
  Dump sets to analyse with 'shearcell analyse --grains ... --contacts ...', one job each, then one
  table (gather) and one report. Paths and globs are relative to the working directory.
type: object
additionalProperties: false
required: [dumpsets]
properties:
  results:
    description: "folder for the analyses, the table and the report"
    type: string
    pattern: "^[A-Za-z0-9_./-]+$"
    default: results/reanalysis
  reference:
    description: "dump set whose xi is xi_el (for xi/xi_el)"
    type: string
    pattern: "^[A-Za-z0-9][A-Za-z0-9_.=-]{0,79}$"
  target_error:
    description: "relative standard errors to aim for, e.g. {mu: 0.02}"
    type: object
    additionalProperties: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
    default: {mu: 0.02}
  dumpsets:
    description: "name -> one dump set; names: letters, digits, . _ - ="
    type: object
    minProperties: 1
    propertyNames: {pattern: "^[A-Za-z0-9][A-Za-z0-9_.=-]{0,79}$"}
    additionalProperties:
      type: object
      additionalProperties: false
      properties:
        grains: {type: string, minLength: 1, description: "dump custom file, list or glob; or a trajectory read through MDAnalysis (.h5md, .trr, ...) with topology"}
        topology: {type: string, minLength: 1, description: "LAMMPS data file (atom_style sphere): the grains' radii and masses, for a grains trajectory that is not a LAMMPS dump"}
        contacts: {type: string, minLength: 1, description: "dump local file or glob"}
        columns: {type: string, description: "canonical=name pairs, e.g. 'ftx=c_pc[5],fty=c_pc[6]'"}
        density: {type: number, exclusiveMinimum: 0}
        shear_rate: {type: number}
        dt: {type: number, exclusiveMinimum: 0}
        log: {type: string}
        dimension: {enum: [2, 3]}
        from_step: {type: integer}
        to_step: {type: integer}
        from_strain: {type: number}
        to_strain: {type: number}
        skip_bad_frames: {type: boolean}
        allow_unmatched: {type: boolean}
        correlations: {type: boolean}
        force_distribution: {type: boolean}
      anyOf:
        - required: [grains]
        - required: [contacts]
