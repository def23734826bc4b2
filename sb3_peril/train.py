"""``python -m sb3_peril.train``: the same as ``sb3-peril train`` (:mod:`sb3_peril.zoo.train` documents its flags)."""

if __name__ == "__main__":
    from sb3_peril.zoo.train import main

    main()
