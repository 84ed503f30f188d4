$schema: "http://json-schema.org/draft-07/schema#"
title: shearcell sweep configuration
description: >
  A list of sweeps (a partial scene and a product over parameter values) and/or explicit scenes.
  Every expanded scene is validated against scene.schema.yaml by shearcell.
type: object
additionalProperties: false
properties:
  results:
    description: "folder for runs and tables (relative to the working directory)"
    type: string
    pattern: "^[A-Za-z0-9_./-]+$"
    default: results
  mpi_ranks:
    description: "MPI ranks per run, 1 to 1024"
    type: integer
    minimum: 1
    maximum: 1024
    default: 1
  timeout:
    description: "wall-clock limit of one run in seconds (0: none)"
    type: number
    minimum: 0
    default: 0
  max_runtime:
    description: "longest batch job in minutes (a cluster's limit); longer runs continue from their checkpoints in further jobs"
    type: integer
    minimum: 1
    maximum: 525600
    default: 1440
  stability_full:
    description: "target 'stability': true runs the full set of config/stability.yaml (a cluster), false the reduced one"
    type: boolean
    default: false
  reference:
    description: "run name of the binary-collision reference state (xi_el) for xi/xi_el"
    type: string
    pattern: "^[A-Za-z0-9][A-Za-z0-9_.=-]{0,79}$"
  target_error:
    description: "relative standard errors to aim for, e.g. {mu: 0.02}; the report predicts the run length from them. To make the runs themselves stop when they reach their errors, give the scene field target_error (with strain.sampling_max) under defaults or a sweep's scene (docs/adaptive.md)"
    type: object
    default: {mu: 0.02}
    additionalProperties: {type: number, exclusiveMinimum: 0, maximum: 1}
  defaults:
    description: "partial scene merged under every run"
    type: object
    default: {}
  sweeps:
    type: array
    default: []
    items:
      type: object
      additionalProperties: false
      required: [name]
      properties:
        name: {type: string, pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]{0,40}$", description: "sweep name"}
        scene: {type: object, default: {}, description: "partial scene for this sweep"}
        product:
          description: "dotted scene keys to lists of values, e.g. loading.I: [0.01, 0.1]"
          type: object
          default: {}
          propertyNames: {pattern: "^[a-z_A-Z]+(\\.[a-z_A-Z]+)*$"}
          additionalProperties: {type: array, minItems: 1}
  scenes:
    type: array
    default: []
    items: {type: object}
