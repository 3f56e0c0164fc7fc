"""The paper's sequential design method (§7–§9): the design space, the evaluation of one design with a rule-based
controller and the Table 2 constraints, the maximin Latin hypercube, and the multi-start SQP from its best points.
"""
