"""The pipeline: the program, the path and the timing composed into one streaming plan.

stages (the servo stages in order), front (interpreter, path and stage 1, in this process or
the second: front_process), planner (plan_program, plan_chunks), runner (PlanOptions and the
machine's loading, shared by the CLI and the API), envelope (the travel check on the plan).
"""
