"""The paper's modules, as the planners use them: search (ant-colony optimisation over a
pheromone grid, ``aco``), attack (parallel approach, ``attack``), threat avoidance (``avoid``,
over the Dubins paths of ``dubins``) and communication (messages and Eq. 14, ``comm``)."""
